"""The optimal MTLA (paper section "Optimal MTLA", scheme OMTLA_scheme): the non-optimal MTLA's
reference profile optimised by NMPC under red-phase position constraints.

One decision (`NmpcAdvisor.advise`): the "State Constraints" block (`nmpc_constraints`, flow
charts FlowChart_SC_1..4, eq. constr_inter) gives s_min(t_k), s_max(t_k) from the phases of the
(at most two) lights in the 6 s horizon and the MTLA's N_green / N_pass; the "MPC" block solves
the OCP of eq. ProbFormulation (`nmpc_ocp`) tracking the MTLA's v_ref(t), a_ref(t)
(`MtlaResult.reference`); the warning is triggered from the optimal profile.

Choices where the paper is silent (documented and tested):

- *Relaxation by design.* The OCP keeps hard position bounds; it is the constraint generator that
  never asks for the impossible: it checks every decision and bound against two witness
  trajectories of the OCP's own model (the fastest stop and the fastest progress, `nmpc_reach`)
  and moves what cannot be met to them (`PositionBounds.relaxed`, `NmpcResult.relaxed`), so a
  position bound never makes the OCP infeasible. (An exact-penalty slack on the bounds was tried
  first: fatrop converges badly on it.)
- *No terminal constraint* (as the paper). A plan may therefore reach a red line at the end of
  the horizon still moving (see the golden test); only its first step is applied, and every next
  plan must again stay before the line for 6 s, which is longer than the jerk-limited stop from
  the urban limit (about 5.3 s from 50 km/h at 2 m/s³); the stress benchmark and tests check
  that the closed loop never crosses a red.
- *Measured acceleration.* It is moved into the set from which the OCP is feasible
  (`nmpc_reach.project_accel`) before the solve; the profile starts from that value.
- *Friction.* One μ for the horizon (the caller passes the lowest on the reachable stretch).
- *Checks.* The solver's success flag is read on every call and the returned trajectory is
  checked against every constraint (`nmpc_ocp.check_trajectory`); on failure, an exception, or
  a decision longer than `deadline_ms`, the result falls back to the non-optimal reference with
  reason `solver-failed` or `deadline` (the MTLA's warning), and the vehicle's warm start is
  dropped. The wall time measured (`solve_ms`) covers the whole decision (constraints, solve,
  checks).
- *Warning* (paper: "the new optimal acceleration profile is used to trigger the warning"): the
  speed change the optimal profile plans over the first `warning_window_s` (the horizon, 6 s),
  i.e. its mean acceleration there, against a dead band of `warning_dv_mps` (0.3 m/s, the
  MTLA's `dead_band_mps`): above it green (speed up), below minus it red (slow down), else none
  — the MTLA's semantics (green when v_ref > v, red when v_ref < v); a warning stays on until the
  change falls below half the band (hysteresis). No warning when the MTLA is not active.
- *Two solvers.* The same OCP is built twice: for warm starts with a small initial barrier
  parameter (`mu_init`, fast when the guess is close) and for cold starts with fatrop's
  robust defaults (`cold_mu_init` 0.1, bound push 1e-2). A vehicle without a warm start, or
  whose warm solve fails, is solved by the second from a guess integrated from the reference
  (within the deadline), before any fallback.
- *Warm start.* Per vehicle: the last optimal trajectory shifted by the time elapsed (whole
  steps), extrapolated with zero jerk (with ipopt also its multipliers, shifted: a full warm
  start; fatrop takes a primal start only); none (a cold start from the reference) after more than
  `max_shift_s` or a fallback.

Build once, solve many: `NmpcAdvisor` builds the solver once (per process, shared by every
vehicle); each call passes only numbers. Units: m, s, m/s, m/s², m/s³.
"""

import dataclasses
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from services.advisory.nmpc_constraints import (
    ConstraintParams,
    MtlaPlanLike,
    PositionBounds,
    position_bounds,
)
from services.advisory.nmpc_ocp import (
    ROWS_PER_STAGE,
    STRIDE,
    FloatArray,
    NmpcParams,
    NmpcSolver,
    SolveOutput,
    Trajectory,
    VehicleNumbers,
    check_trajectory,
    cold_trajectory,
    shift_block,
    shift_trajectory,
)
from services.advisory.nmpc_reach import project_accel
from services.contract.models import Advisory, Profile, Reason, SignalState, Warning
from services.contract.scenario import DEFAULT_MU, VehicleModel

__all__ = ["MtlaLike", "NmpcAdvisor", "NmpcParams", "NmpcResult", "VehicleNumbers"]

log = logging.getLogger(__name__)
DEFAULT_MODEL = VehicleModel()


@dataclass
class _Warm:
    """One vehicle's warm start: the last optimal trajectory at time t (ipopt: its duals)."""

    t_s: float
    traj: Trajectory
    lam_x: FloatArray | None = None
    lam_g: FloatArray | None = None
    warning: Warning = "none"


class MtlaLike(Protocol):
    """What the NMPC reads of an `MtlaResult` (services.advisory.mtla)."""

    @property
    def active(self) -> bool: ...
    @property
    def warning(self) -> Warning: ...
    @property
    def reason(self) -> str: ...
    @property
    def n_green(self) -> int: ...
    @property
    def targets(self) -> Any: ...
    def reference(self, horizon_s: float, dt_s: float) -> tuple[FloatArray, FloatArray]: ...
    def to_advisory(
        self,
        vehicle_id: str,
        sample_timestamp: float,
        compute_ms: float,
        mode: str = "mtla",
        road_id: str | None = None,
    ) -> Advisory: ...


@dataclass(frozen=True)
class NmpcResult:
    """One NMPC decision: the profile over the horizon (optimal, or the reference on fallback).

    `s`, `v`, `a` hold the nodes k = 0..N, `j` the N intervals; `t_s` is the time of node 0.
    """

    t_s: float
    dt_s: float
    s: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray
    success: bool
    reason: str
    """a `Reason` value: the MTLA's when the solve succeeded, else solver-failed / deadline"""
    solve_ms: float
    warning: Warning
    iterations: int = 0
    relaxed: bool = False
    """a position bound had to be moved to what the state can still do (see
    `nmpc_constraints`): the profile stops (or goes) as early as physics allows"""
    failure: str = ""
    """what failed (solver status or violated constraint), empty on success"""
    bounds: PositionBounds | None = None
    mtla: MtlaLike | None = field(default=None, repr=False)

    @property
    def a_next(self) -> float:
        """The optimal acceleration of the next node (what a driver applies now) [m/s²]."""
        return float(self.a[1])

    def profile(self) -> Profile:
        """The contract `Profile` of this result (speeds clipped at 0)."""
        return Profile(
            dt_s=self.dt_s,
            v_mps=[max(0.0, float(x)) for x in self.v],
            a_mps2=[float(x) for x in self.a],
        )

    def to_advisory(
        self,
        vehicle_id: str,
        sample_timestamp: float,
        compute_ms: float | None = None,
        road_id: str | None = None,
    ) -> Advisory:
        """The contract `Advisory` (mode `nmpc`): the MTLA's fields, this result's warning,
        reason and profile; `compute_ms` defaults to `solve_ms`."""
        ms = self.solve_ms if compute_ms is None else compute_ms
        update: dict[str, Any] = {
            "warning": self.warning,
            "reason": self.reason,
            "profile": self.profile(),
            "a_ref_mps2": self.a_next,
        }
        if self.mtla is not None:
            base = self.mtla.to_advisory(vehicle_id, sample_timestamp, ms, "nmpc", road_id)
            return base.model_copy(update=update)
        return Advisory(
            vehicle_id=vehicle_id,
            timestamp=self.t_s,
            sample_timestamp=sample_timestamp,
            mode="nmpc",
            road_id=road_id,
            s_m=float(self.s[0]),
            compute_ms=ms,
            **update,
        )


def _warning_from(v: FloatArray, params: NmpcParams, previous: Warning) -> Warning:
    """Warning from the optimal profile's speed change over the warning window (module doc)."""
    k = min(max(1, round(params.warning_window_s / params.dt_s)), v.shape[0] - 1)
    dv = float(v[k] - v[0])
    band = params.warning_dv_mps
    if dv > band or (previous == "green" and dv > band / 2):
        return "green"
    if dv < -band or (previous == "red" and dv < -band / 2):
        return "red"
    return "none"


class NmpcAdvisor:
    """The optimal MTLA for many vehicles: the solver built once, one warm start per vehicle."""

    def __init__(
        self,
        params: NmpcParams | None = None,
        constraint_params: ConstraintParams | None = None,
    ) -> None:
        params = params or NmpcParams()
        self.params = params
        self.constraint_params = constraint_params or ConstraintParams(
            horizon_s=params.horizon_s, dt_s=params.dt_s
        )
        if (
            abs(self.constraint_params.horizon_s - params.horizon_s) > 1e-9
            or abs(self.constraint_params.dt_s - params.dt_s) > 1e-9
        ):
            raise ValueError("constraint_params must use the NMPC's horizon_s and dt_s")
        self.solver = NmpcSolver(params)
        self.cold_solver = NmpcSolver(
            dataclasses.replace(params, mu_init=params.cold_mu_init, bound_push=1e-2)
        )
        self._warm: dict[str, _Warm] = {}
        self._numbers: dict[VehicleModel, VehicleNumbers] = {}

    def forget(self, vehicle_id: str) -> None:
        """Drop a vehicle's warm start (it left, or its state jumped)."""
        self._warm.pop(vehicle_id, None)

    def vehicles(self) -> list[str]:
        """Vehicles holding a warm start."""
        return list(self._warm)

    def numbers(self, model: VehicleModel) -> VehicleNumbers:
        """The OCP numbers of `model` (cached)."""
        nums = self._numbers.get(model)
        if nums is None:
            nums = VehicleNumbers.from_model(model)
            self._numbers[model] = nums
        return nums

    def advise(
        self,
        vehicle_id: str,
        *,
        mtla: MtlaLike | None,
        signals: Sequence[SignalState],
        s_m: float,
        v_mps: float,
        a_mps2: float,
        t_s: float,
        model: VehicleModel = DEFAULT_MODEL,
        mu: float = DEFAULT_MU,
        v_ref: FloatArray | None = None,
        a_ref: FloatArray | None = None,
    ) -> NmpcResult:
        """One optimal-MTLA decision for `vehicle_id` at time `t_s` (s, the signals' clock) from
        the front abscissa `s_m` (m), speed `v_mps` (m/s) and acceleration `a_mps2` (m/s²).

        The reference is the MTLA's (`mtla.reference(horizon, dt)`) unless `v_ref`/`a_ref`
        (N+1 values each) are given; without either, holding the speed. `mu` is the friction
        for the horizon. Raises ValueError on a non-finite state, a negative speed, μ outside
        [0, 1.5] or a reference of the wrong length.
        """
        pr = self.params
        n = pr.n_intervals
        t_start = time.perf_counter()
        if not (math.isfinite(s_m) and math.isfinite(v_mps) and math.isfinite(a_mps2)):
            raise ValueError(f"state must be finite, got s={s_m}, v={v_mps}, a={a_mps2}")
        if not math.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s}")
        if v_mps < 0.0:
            raise ValueError(f"v_mps must be >= 0, got {v_mps}")
        if not (0.0 <= mu <= 1.5):
            raise ValueError(f"mu must be in [0, 1.5], got {mu}")
        if v_ref is None or a_ref is None:
            if mtla is None:
                v_ref, a_ref = np.full(n + 1, v_mps), np.zeros(n + 1)
            else:
                v_ref, a_ref = mtla.reference(pr.horizon_s, pr.dt_s)
        v_ref = np.asarray(v_ref, dtype=np.float64)
        a_ref = np.asarray(a_ref, dtype=np.float64)
        if v_ref.shape != (n + 1,) or a_ref.shape != (n + 1,):
            raise ValueError(f"v_ref and a_ref must have {n + 1} values each")
        if not (np.isfinite(v_ref).all() and np.isfinite(a_ref).all()):
            raise ValueError("v_ref and a_ref must be finite")
        veh = self.numbers(model)
        lim = veh.limits(mu, v_mps + veh.a_max * pr.horizon_s)
        a0 = project_accel(a_mps2, v_mps, lim, pr.dt_s)
        x0 = (s_m, v_mps, a0)
        plan: MtlaPlanLike | None = mtla
        bounds = position_bounds(
            signals, plan, s_m, t_s, params=self.constraint_params, state=(v_mps, a0), limits=lim
        )
        warm = self._warm.get(vehicle_id)
        previous_warning: Warning = warm.warning if warm is not None else "none"
        attempts: list[
            tuple[NmpcSolver, Trajectory | None, FloatArray | None, FloatArray | None]
        ] = []
        if warm is not None and -1e-9 <= t_s - warm.t_s <= pr.max_shift_s + 1e-9:
            steps = round((t_s - warm.t_s) / pr.dt_s)
            lam_x0 = lam_g0 = None
            if warm.lam_x is not None and warm.lam_g is not None:
                lam_x0 = shift_block(warm.lam_x, steps, STRIDE)
                lam_g0 = shift_block(warm.lam_g, steps, ROWS_PER_STAGE)
            attempts.append(
                (self.solver, shift_trajectory(warm.traj, steps, pr.dt_s), lam_x0, lam_g0)
            )
        attempts.append((self.cold_solver, None, None, None))  # guess made only if needed
        failure = ""
        iterations = 0
        traj: Trajectory | None = None
        out: SolveOutput | None = None
        for solver, shifted, lam_x0, lam_g0 in attempts:
            if (time.perf_counter() - t_start) * 1e3 > pr.deadline_ms:
                failure = failure or "no time left for a solve"
                break
            guess = shifted or cold_trajectory(x0, v_ref, bounds.s_max, pr.dt_s)
            w0 = solver.pack(guess, s_m)
            w0[:3] = (0.0, x0[1], x0[2])
            try:
                out = solver.solve(
                    x0=x0,
                    v_ref=v_ref,
                    a_ref=a_ref,
                    bounds=bounds,
                    veh=veh,
                    mu=mu,
                    w0=w0,
                    lam_x0=lam_x0,
                    lam_g0=lam_g0,
                )
            except RuntimeError as exc:
                failure = f"solver raised: {exc}"
                continue
            iterations += out.iterations
            if not out.success:
                failure = f"solver status {out.status}"
                continue
            cand = solver.unpack(out.x, s_m)
            bad = check_trajectory(
                cand, x0=x0, bounds=bounds, veh=veh, mu=mu, dt=pr.dt_s, tol=pr.check_tol
            )
            if bad:
                failure = "violates " + ", ".join(bad)
                continue
            traj, failure = cand, ""
            break
        solve_ms = (time.perf_counter() - t_start) * 1e3
        if traj is None or solve_ms > pr.deadline_ms:
            late = solve_ms > pr.deadline_ms
            reason = Reason.DEADLINE if late else Reason.SOLVER_FAILED
            if late:
                failure = f"decision took {solve_ms:.2f} ms > deadline {pr.deadline_ms:g} ms" + (
                    f" ({failure})" if failure else ""
                )
            log.warning("nmpc %s: %s; falling back to the MTLA reference", vehicle_id, failure)
            self._warm.pop(vehicle_id, None)
            return self._fallback(
                t_s=t_s,
                x0=x0,
                v_ref=v_ref,
                a_ref=a_ref,
                mtla=mtla,
                reason=reason.value,
                solve_ms=solve_ms,
                iterations=iterations,
                failure=failure,
                bounds=bounds,
            )
        active = mtla is None or mtla.active
        warning: Warning = _warning_from(traj.v, pr, previous_warning) if active else "none"
        keep_duals = pr.solver == "ipopt"
        self._warm[vehicle_id] = _Warm(
            t_s=t_s,
            traj=traj,
            lam_x=out.lam_x if keep_duals and out is not None else None,
            lam_g=out.lam_g if keep_duals and out is not None else None,
            warning=warning,
        )
        return NmpcResult(
            t_s=t_s,
            dt_s=pr.dt_s,
            s=traj.s.copy(),
            v=traj.v.copy(),
            a=traj.a.copy(),
            j=traj.j.copy(),
            success=True,
            reason=mtla.reason if mtla is not None else Reason.OK.value,
            solve_ms=solve_ms,
            warning=warning,
            iterations=iterations,
            relaxed=bounds.relaxed,
            bounds=bounds,
            mtla=mtla,
        )

    def _fallback(
        self,
        *,
        t_s: float,
        x0: tuple[float, float, float],
        v_ref: FloatArray,
        a_ref: FloatArray,
        mtla: MtlaLike | None,
        reason: str,
        solve_ms: float,
        iterations: int,
        failure: str,
        bounds: PositionBounds,
    ) -> NmpcResult:
        """The non-optimal reference as the profile (reason says why), the MTLA's warning."""
        dt = self.params.dt_s
        v = np.maximum(v_ref, 0.0)
        s = x0[0] + np.concatenate(([0.0], np.cumsum((v[:-1] + v[1:]) * dt / 2)))
        return NmpcResult(
            t_s=t_s,
            dt_s=dt,
            s=s,
            v=v.copy(),
            a=a_ref.copy(),
            j=np.diff(a_ref) / dt,
            success=False,
            reason=reason,
            solve_ms=solve_ms,
            warning=mtla.warning if mtla is not None and mtla.active else "none",
            iterations=iterations,
            failure=failure,
            relaxed=bounds.relaxed,
            bounds=bounds,
            mtla=mtla,
        )
