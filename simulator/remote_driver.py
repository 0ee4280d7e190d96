"""Advised drivers whose edge half is the real advisory service: `Advisory` -> `Advice`.

`advice_from_advisory` turns an `Advisory` received over Zenoh into the simulator's `Advice`,
the value the driver's vehicle half follows (v_ref, a_ref, warning, reason, targets as signal
ids, profile). Choices:
- an advisory with reason `off-road` or `no-map` is no advice (None): the in-process edge gives
  none when it cannot localize the fix, and the vehicle keeps the last advice it got;
- mode `nmpc` with a profile: `detail` is the `NmpcResult` the vehicle half needs, rebuilt from
  the profile: node 0 at the sample's time and abscissa (`Advisory.s_m`), abscissas integrated
  with the OCP's own model (the triple integrator with piecewise-constant jerk,
  s[k+1] = s[k] + v[k]·dt + a[k]·dt²/2 + j[k]·dt³/6, j[k] = (a[k+1] - a[k])/dt); it counts as a
  successful solve unless the reason is `solver-failed` or `deadline` (the NMPC's fallbacks);
  its `mtla` is the MTLA decision as far as the Advisory carries it (`MtlaResult`: active
  unless the reason is `inactive` or `no-signal-data`, the MTLA's only inactive outcomes; v_ref,
  admissible speeds, targets without their planned arrival, N_green; a_ref and the warning are
  the NMPC's, which is what the Advisory has).

`RemoteDriver` is an advised driver with only its vehicle half (`AdviceFollower` for `mtla`,
`NmpcFollower` for `nmpc`); its `advise` is never called, the service answers instead, so no
solver is built in the simulator's process.
"""

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from services.advisory.mtla import MtlaResult, PlannedPass
from services.contract.models import Advisory, Reason
from simulator.drivers.base import Advice, Command, DriverContext, EdgeSample, Observation

NO_ADVICE_REASONS = frozenset({Reason.OFF_ROAD.value, Reason.NO_MAP.value})
"""Reasons of advisories that carry no advice for the vehicle (see the module docstring)."""
FALLBACK_REASONS = frozenset({Reason.SOLVER_FAILED.value, Reason.DEADLINE.value})
"""Reasons of an NMPC advisory that fell back to the non-optimal reference."""
ADVISED = ("mtla", "nmpc")
"""Drivers whose advice can come from the advisory service (its `--mode`)."""


INACTIVE_REASONS = frozenset({Reason.INACTIVE.value, Reason.NO_SIGNAL_DATA.value})
"""Reasons with which the MTLA is not active (`services.advisory.mtla.advise_mtla`)."""


def mtla_part(advisory: Advisory, sample_t_s: float, v_mps: float) -> MtlaResult:
    """The MTLA decision an `Advisory` carries (see the module docstring)."""
    return MtlaResult(
        active=advisory.reason not in INACTIVE_REASONS,
        warning=advisory.warning,
        reason=advisory.reason,
        v_ref_mps=advisory.v_ref_mps,
        a_ref_mps2=advisory.a_ref_mps2,
        v_adm_mps=advisory.v_adm_mps,
        targets=tuple(
            PlannedPass(t.signal_id, t.s_m, t.green_index, t.window, math.nan)
            for t in advisory.targets
        ),
        n_green=advisory.n_green or 0,
        t_s=sample_t_s,
        s_m=advisory.s_m if advisory.s_m is not None else 0.0,
        v_mps=v_mps,
    )


def _nmpc_detail(advisory: Advisory, sample_t_s: float) -> object:
    from services.advisory.nmpc import NmpcResult  # noqa: PLC0415 (loads CasADi: nmpc only)

    profile = advisory.profile
    assert profile is not None
    dt = profile.dt_s
    v = np.asarray(profile.v_mps, dtype=float)
    a = np.asarray(profile.a_mps2, dtype=float)
    j = np.diff(a) / dt
    s = np.empty_like(v)
    s[0] = advisory.s_m if advisory.s_m is not None else 0.0
    for k in range(len(v) - 1):
        s[k + 1] = s[k] + v[k] * dt + a[k] * dt * dt / 2 + j[k] * dt**3 / 6
    return NmpcResult(
        t_s=sample_t_s,
        dt_s=dt,
        s=s,
        v=v,
        a=a,
        j=j,
        success=advisory.reason not in FALLBACK_REASONS,
        reason=advisory.reason,
        solve_ms=advisory.compute_ms,
        warning=advisory.warning,
        mtla=mtla_part(advisory, sample_t_s, float(v[0])),
    )


def advice_from_advisory(advisory: Advisory, sample_t_s: float) -> Advice | None:
    """The `Advice` an `Advisory` carries for the sample taken at scenario time `sample_t_s`
    (s), or None when it carries none (see the module docstring)."""
    if advisory.reason in NO_ADVICE_REASONS:
        return None
    profile = advisory.profile
    detail = None
    if advisory.mode == "nmpc" and profile is not None and len(profile.a_mps2) >= 2:
        detail = _nmpc_detail(advisory, sample_t_s)
    return Advice(
        sample_t_s=sample_t_s,
        warning=advisory.warning,
        reason=advisory.reason,
        v_ref_mps=advisory.v_ref_mps,
        a_ref_mps2=advisory.a_ref_mps2,
        targets=tuple(t.signal_id for t in advisory.targets),
        profile_dt_s=profile.dt_s if profile is not None else None,
        profile_a_mps2=tuple(profile.a_mps2) if profile is not None else (),
        detail=detail,
    )


class VehicleHalf(Protocol):
    """What a vehicle half is: a command for each control step."""

    def command(self, obs: Observation) -> Command:
        """The command for this step."""
        ...


def vehicle_half(name: str) -> Callable[[DriverContext], VehicleHalf]:
    """The vehicle half of advised driver `name` (`mtla` or `nmpc`); ValueError otherwise."""
    if name == "mtla":
        from simulator.drivers.mtla import AdviceFollower  # noqa: PLC0415

        return AdviceFollower
    if name == "nmpc":
        from simulator.drivers.nmpc import NmpcFollower  # noqa: PLC0415 (loads CasADi)

        return NmpcFollower
    raise ValueError(f"driver {name!r} takes no advice from the advisory service")


class RemoteDriver:
    """Advised driver `name` whose advice comes from the advisory service."""

    advised = True

    def __init__(self, name: str) -> None:
        self.name = name
        self._make = vehicle_half(name)
        self._half: VehicleHalf | None = None

    def reset(self, ctx: DriverContext) -> None:
        """A fresh vehicle half for one vehicle."""
        self._half = self._make(ctx)

    def advise(self, sample: EdgeSample) -> Advice | None:
        """Never called: the advisory service is the edge half."""
        raise RuntimeError(f"driver {self.name!r} takes its advice from the advisory service")

    def command(self, obs: Observation) -> Command:
        """Vehicle half: follow the advice delivered."""
        if self._half is None:
            raise RuntimeError("reset() was not called")
        return self._half.command(obs)
