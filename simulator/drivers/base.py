"""The driver protocol of the simulator, and the values that cross it.

A driver has two halves, because an advised driver's advice is computed at the edge from a
sample that crossed the network, while its foot acts in the vehicle at every control step:

- **edge half** — `advise(sample) -> Advice | None`: called by the runner when a vehicle sample
  (GPS fix map-matched to an abscissa, with the latest CAN speed/acceleration and tyre μ)
  reaches the edge, i.e. `network.latency_ms` after it was taken, unless the link lost it.
  "Now" is `sample.t_s`, never the wall clock. The `Advice` returned travels back over the link
  (latency, loss) and reaches the vehicle later; the runner measures the wall time of this call
  and reports it as `advisory_compute_ms`. Unadvised drivers return None.
- **vehicle half** — `command(obs) -> Command`: called every control step with the true state
  and the last `Advice` delivered to the vehicle (`obs.advice`, None until one arrives; a lost
  advice leaves the previous one in place). It returns the commanded acceleration and what it
  reports for the step (warning shown, v_ref, a_ref, a guard intervention).

`reset(ctx)` is called once per vehicle before the run with everything static: the scenario, the
vehicle and its model, the contract `Road`, the ground-truth signal controllers, the map's
`FrictionProfile`, the step and a seeded generator.

Writing a new driver (e.g. `drivers/nmpc.py` for the NMPC-advised driver 2) is one module plus
one line in `simulator.drivers.DRIVERS`:

    class NmpcDriver:
        name = "nmpc"
        advised = True

        def reset(self, ctx: DriverContext) -> None:
            self.mtla = MtlaAdvisor(ctx)             # simulator.drivers.mtla: corridor cache
            self.solver = build_solver_once(ctx.model, ctx.dt_s)
            self.follow = AdviceFollower(ctx)        # simulator.drivers.mtla: guard included

        def advise(self, sample: EdgeSample) -> Advice | None:
            result = self.mtla.advise(sample)        # MtlaResult for (s, v, t)
            sol = self.solver.solve(sample.s_m, sample.v_mps, sample.a_mps2, sample.t_s, result)
            return Advice(sample_t_s=sample.t_s, warning=..., reason=..., v_ref_mps=...,
                          a_ref_mps2=sol.a[1], targets=..., profile_dt_s=ctx.dt_s,
                          profile_a_mps2=tuple(sol.a), detail=sol)

        def command(self, obs: Observation) -> Command:
            return self.follow.command(obs)          # or follow obs.advice.profile_a_mps2

The runner never looks inside `Advice.detail`.
"""

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from services.contract.models import FrictionProfile, GpsSample, Road, Warning
from services.contract.scenario import Scenario, VehicleModel, VehicleSpec
from simulator.friction import FrictionMap
from simulator.signals import FixedTimeController


@dataclass(frozen=True)
class DriverContext:
    """Everything static a driver may use (given once per vehicle by `reset`)."""

    scenario: Scenario
    vehicle: VehicleSpec
    model: VehicleModel
    road: Road
    signals: tuple[FixedTimeController, ...]
    """Ground-truth controllers, ordered by stop-line abscissa."""
    friction: FrictionMap
    """The road's friction (ground truth, also what the active map knows)."""
    friction_profile: FrictionProfile
    """The same friction as the contract's `FrictionProfile` (for the advisory library)."""
    dt_s: float
    rng: np.random.Generator


@dataclass(frozen=True)
class EdgeSample:
    """A vehicle sample as the edge sees it after localization (paper "Localization" block).

    `t_s` is the GPS sample's timestamp (scenario s), `s_m` the map-matched abscissa of the
    front (m), `v_mps` and `a_mps2` the latest CAN speed and acceleration that reached the edge
    (the GPS speed and 0 if none yet), `mu` the latest smart-tyre μ (None if none yet).
    """

    vehicle_id: str
    t_s: float
    s_m: float
    v_mps: float
    a_mps2: float
    mu: float | None
    gps: GpsSample


@dataclass(frozen=True)
class Advice:
    """What the edge sends back for one sample (the in-process form of an `Advisory`).

    `targets` are the signal ids the advice plans to pass on green, in order; `profile_*` an
    optional predicted acceleration profile from `sample_t_s` at `profile_dt_s` (NMPC);
    `detail` the algorithm's own result (e.g. an `MtlaResult`), opaque to the runner.
    """

    sample_t_s: float
    warning: Warning
    reason: str
    v_ref_mps: float | None
    a_ref_mps2: float | None
    targets: tuple[str, ...] = ()
    profile_dt_s: float | None = None
    profile_a_mps2: tuple[float, ...] = ()
    detail: object = field(default=None, compare=False)


@dataclass(frozen=True)
class Observation:
    """What the vehicle half sees at a control step (true state, SI units).

    `a_mps2` is the acceleration applied over the previous step; `mu` the friction under the
    vehicle; `advice` the last advice delivered (None if none yet).
    """

    t_s: float
    s_m: float
    v_mps: float
    a_mps2: float
    mu: float
    advice: Advice | None


@dataclass(frozen=True)
class Command:
    """A driver's decision for one step.

    `accel_mps2` is the commanded acceleration (the vehicle clamps it to its limits);
    `warning`, `v_ref_mps`, `a_ref_mps2` what the driver was shown; `guard_signal` the id of
    the light whose stop line the guard started protecting this step against the advice (an
    advice defect, counted as `guard_interventions`), else None.
    """

    accel_mps2: float
    warning: Warning = "none"
    v_ref_mps: float | None = None
    a_ref_mps2: float | None = None
    guard_signal: str | None = None


class Driver(Protocol):
    """A simulated driver (see the module docstring for the two halves)."""

    name: str
    """Registry name, also the key in summary.json and the CSV file name."""
    advised: bool
    """True if `advise` produces advice (the runner then runs the link and the edge)."""

    def reset(self, ctx: DriverContext) -> None:
        """Prepare for one vehicle's run."""
        ...

    def advise(self, sample: EdgeSample) -> Advice | None:
        """Edge half: the advice for one sample that reached the edge."""
        ...

    def command(self, obs: Observation) -> Command:
        """Vehicle half: the command for this control step."""
        ...
