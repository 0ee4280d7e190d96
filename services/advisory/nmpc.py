"""The optimal MTLA: NMPC over the non-optimal MTLA's reference (paper eq. ProbFormulation).

The OCP, on a horizon of N = 60 intervals of dt = 0.1 s (6 s), states s, v, a, control j::

    min  Σ_{k=0..N} dt·[w_v (v_k - v_ref,k)² + w_a (a_k - a_ref,k)²] + Σ_{k<N} dt·w_j j_k²
    s.t. (s, v, a)_{k+1} = exact integration of j_k over dt (s' = v, v' = a, a' = j)
         F_lo <= m a_k + ½ ρ A_f C_d v_k² + m g C_r <= F_hi,   F_lo = max(F_min, -μ m g),
                                                                F_hi = min(F_max,  μ m g)
         s_min,k <= s_k <= s_max,k,  v_k >= 0,  a_k <= a_max,  j_min <= j_k <= j_max

for k = 1..N (node 0 is the measured state, fixed). The dynamics are the exact discretisation of
the triple integrator for a piecewise-constant jerk; the force balance of eq. ProbFormulation
defines the tyre force F, which is bounded. s_min/s_max come from `nmpc_constraints` (flow
charts FlowChart_SC_1..4, eq. constr_inter). References v_ref, a_ref are the non-optimal MTLA's
UAM+CSM profile (`MtlaResult.reference`).

Choices where the paper is silent (documented and tested):

- *Relaxation by design.* Two solvers are built: the OCP above (hard position bounds, the fast
  path) and the same OCP whose position bounds carry a slack σ_k >= 0 with an exact L1 penalty
  (``+ Σ dt·(w_σ1 σ_k + w_σ2 σ_k²)``, ``s_min - σ <= s <= s_max + σ``), which is never
  infeasible: whenever the hard bounds can be met its solution has σ = 0, and when physics cannot
  meet them (a stale light 20 m ahead at speed, a signal that changed under the vehicle) the
  vehicle stops as close to the line as it can. The soft OCP is used when the constraint
  generator reports a bound the state cannot meet (``relaxed`` "cannot-stop" or "dilemma") and
  when the hard solve fails; any use is reported (`NmpcResult.position_violation_m`).
- *No terminal constraint* (as the paper): the horizon (6 s) is longer than the jerk-limited stop
  from the urban limit, and the stress benchmark checks that the closed loop never crosses a red.
- *Relative positions.* The OCP works in s - s0, so that its conditioning and the
  interior-point initialisation do not depend on where the vehicle is on the road.
- *Measured acceleration.* It is moved into the set from which the OCP is feasible
  (`nmpc_reach.project_accel`) before the solve; the profile starts from that value.
- *Friction.* One μ for the horizon (the caller passes the lowest on the reachable stretch).
- *Checks.* The solver's success flag is read on every call and the returned trajectory is
  checked against every constraint (`check_trajectory`); on failure of both solvers, an
  exception, or a decision longer than `deadline_ms`, the result falls back to the non-optimal
  reference with reason `solver-failed` or `deadline`, and the vehicle's warm start is dropped.
- *Warning* (paper: "the new optimal acceleration profile is used to trigger the warning"):
  the mean optimal acceleration over the first `warning_window_s` (1 s) against a dead band:
  above +`warning_band_mps2` green (speed up), below -band red (slow down), else none, with a
  hysteresis (a warning stays on until the mean falls below half the band). No warning when the
  MTLA is not active; on fallback, the MTLA's warning.

Build once, solve many: `NmpcSolver` builds one parametric CasADi `nlpsol` (fatrop with
structure detection by default, or ipopt) per process; each call passes only numbers
(initial state, references, bounds, vehicle numbers) and a shifted warm start. `NmpcAdvisor`
holds the solvers and one warm start per vehicle.
"""

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import casadi as ca
import numpy as np
import numpy.typing as npt

from services.advisory.nmpc_constraints import (
    ConstraintParams,
    MtlaPlanLike,
    PositionBounds,
    position_bounds,
)
from services.advisory.nmpc_reach import Limits, project_accel
from services.contract.models import Advisory, Profile, Reason, SignalState, Warning
from services.contract.scenario import DEFAULT_MU, VehicleModel

log = logging.getLogger(__name__)

G_MPS2 = 9.81
INF = math.inf
FloatArray = npt.NDArray[np.float64]
SolverName = Literal["fatrop", "ipopt"]

DEFAULT_MODEL = VehicleModel()


@dataclass(frozen=True)
class NmpcParams:
    """Parameters of the NMPC (weights, horizon, solver, checks, warning). Units in brackets."""

    horizon_s: float = 6.0
    """prediction horizon t_f [s] (paper: 6 s)"""
    dt_s: float = 0.1
    """node spacing = control period [s]; coarser lets the vehicle slip over the line"""
    w_v: float = 1.0
    """weight of (v - v_ref)² [1/(m²/s²)·1/s]"""
    w_a: float = 1.0
    """weight of (a - a_ref)² [1/(m²/s⁴)·1/s]"""
    w_j: float = 2.0
    """weight of j² [1/(m²/s⁶)·1/s]"""
    slack_l1: float = 1.0e4
    """exact-penalty weight of the position slack [1/(m·s)]"""
    slack_l2: float = 1.0e2
    """quadratic weight of the position slack [1/(m²·s)]"""
    solver: SolverName = "fatrop"
    max_iter: int = 100
    tol: float = 1e-4
    """solver tolerance (fatrop `tol`, ipopt `tol`); feasibility is checked separately"""
    mu_init: float = 1e-3
    """initial barrier parameter (small: the shifted warm start is close to the solution)"""
    deadline_ms: float = 20.0
    """a solve longer than this falls back to the reference (reason `deadline`) [ms]"""
    check_tol: float = 1e-4
    """tolerance of the trajectory check (m, m/s, m/s², m/s³; forces in N/m·this)"""
    position_tol_m: float = 1e-3
    """position-bound use below this is not reported as a violation [m]"""
    warning_window_s: float = 1.0
    warning_band_mps2: float = 0.2
    max_shift_s: float = 1.0
    """warm starts older than this are dropped (cold start) [s]"""

    def __post_init__(self) -> None:
        n = self.horizon_s / self.dt_s
        if not (self.dt_s > 0.0 and self.horizon_s > 0.0 and abs(n - round(n)) < 1e-9):
            raise ValueError(f"horizon_s {self.horizon_s} must be a multiple of dt_s {self.dt_s}")
        for name in ("w_v", "w_a", "w_j", "slack_l1", "slack_l2"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.w_j <= 0.0:
            raise ValueError("w_j must be > 0 (the problem needs a strictly convex jerk cost)")
        if self.solver not in ("fatrop", "ipopt"):
            raise ValueError(f"solver must be 'fatrop' or 'ipopt', got {self.solver!r}")
        if self.max_iter < 0 or self.deadline_ms <= 0.0:
            raise ValueError("max_iter must be >= 0 and deadline_ms > 0")

    @property
    def n_intervals(self) -> int:
        """N, the number of intervals."""
        return round(self.horizon_s / self.dt_s)


@dataclass(frozen=True)
class VehicleNumbers:
    """The numbers of a `VehicleModel` the OCP uses (per call: one solver serves every vehicle)."""

    mass_kg: float
    drag_per_mass: float
    """½ ρ A_f C_d / m [1/m]"""
    roll_accel: float
    """g C_r [m/s²]"""
    f_min_n: float
    f_max_n: float
    a_max: float
    j_min: float
    j_max: float

    @classmethod
    def from_model(cls, model: VehicleModel) -> "VehicleNumbers":
        """The numbers of `model`."""
        k_drag = 0.5 * model.air_density_kgpm3 * model.frontal_area_m2 * model.drag_coefficient
        return cls(
            mass_kg=model.mass_kg,
            drag_per_mass=k_drag / model.mass_kg,
            roll_accel=G_MPS2 * model.rolling_resistance,
            f_min_n=model.f_min_n,
            f_max_n=model.f_max_n,
            a_max=model.a_max_mps2,
            j_min=-model.jerk_max_mps3,
            j_max=model.jerk_max_mps3,
        )

    def force_bounds(self, mu: float) -> tuple[float, float]:
        """(F_lo, F_hi) [N]: the powertrain/brake limits and |F| <= μ m g."""
        grip = mu * self.mass_kg * G_MPS2
        return max(self.f_min_n, -grip), min(self.f_max_n, grip)

    def limits(self, mu: float, v_max: float) -> Limits:
        """Kinematic limits for `nmpc_reach`, valid for speeds up to `v_max` (conservative)."""
        f_lo, f_hi = self.force_bounds(mu)
        a_lo = f_lo / self.mass_kg - self.roll_accel
        a_hi = min(
            self.a_max, f_hi / self.mass_kg - self.drag_per_mass * v_max**2 - self.roll_accel
        )
        return Limits(self.j_min, self.j_max, min(a_lo, -1e-3), max(a_hi, 1e-3))


@dataclass(frozen=True)
class Trajectory:
    """States at the nodes k = 0..N (s [m], v [m/s], a [m/s²]), jerk and slack per interval."""

    s: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray
    sigma: FloatArray


def check_trajectory(
    traj: Trajectory,
    *,
    x0: tuple[float, float, float],
    bounds: PositionBounds,
    veh: VehicleNumbers,
    mu: float,
    dt: float,
    tol: float,
) -> tuple[list[str], float]:
    """Check `traj` against every constraint of the OCP (do not trust the solver).

    Returns the list of violated constraints (empty: all hold within `tol`) and the largest
    violation of the position bounds s_min <= s <= s_max [m] (reported, not a failure: the
    bounds are soft by design).
    """
    s, v, a, j = traj.s, traj.v, traj.a, traj.j
    bad: list[str] = []
    if not np.isfinite(np.concatenate((s, v, a, j, traj.sigma))).all():
        return ["non-finite values"], INF
    if max(abs(s[0] - x0[0]), abs(v[0] - x0[1]), abs(a[0] - x0[2])) > tol:
        bad.append("initial state")
    v0_, a0_ = v[:-1], a[:-1]
    res_s = (s[1:] - s[:-1] - v0_ * dt - a0_ * (dt * dt / 2) - j * (dt**3 / 6)) / (1.0 + abs(s[0]))
    res_v = v[1:] - v0_ - a0_ * dt - j * (dt * dt / 2)
    res_a = a[1:] - a0_ - j * dt
    if max(np.abs(res_s).max(), np.abs(res_v).max(), np.abs(res_a).max()) > tol:
        bad.append("dynamics")
    if v[1:].min() < -tol:
        bad.append("v >= 0")
    if a[1:].max() > veh.a_max + tol:
        bad.append("a <= a_max")
    if j.min() < veh.j_min - tol or j.max() > veh.j_max + tol:
        bad.append("j_min <= j <= j_max")
    if traj.sigma.size and traj.sigma.min() < -tol:
        bad.append("slack >= 0")
    f_lo, f_hi = veh.force_bounds(mu)
    force = veh.mass_kg * (a[1:] + veh.drag_per_mass * v[1:] ** 2 + veh.roll_accel)
    f_tol = tol * veh.mass_kg
    if force.min() < f_lo - f_tol or force.max() > f_hi + f_tol:
        bad.append("F_min <= F <= F_max, |F| <= mu m g")
    violation = float(max(0.0, (s[1:] - bounds.s_max[1:]).max(), (bounds.s_min[1:] - s[1:]).max()))
    return bad, violation


@dataclass
class _Warm:
    """One vehicle's warm start: the last solution at time t (and ipopt's duals)."""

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
    position_violation_m: float = 0.0
    """largest use of the soft position bounds (0 when the hard bounds were met)"""
    soft: bool = False
    """the soft-bound OCP (exact penalty) produced this profile"""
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


def _warning_from(a: FloatArray, params: NmpcParams, previous: Warning) -> Warning:
    """Warning from the optimal acceleration (see module doc: mean over the first window)."""
    k = max(1, round(params.warning_window_s / params.dt_s))
    mean = float(np.mean(a[1 : k + 1]))
    band = params.warning_band_mps2
    if mean > band:
        return "green"
    if mean < -band:
        return "red"
    if previous == "green" and mean > band / 2:
        return "green"
    if previous == "red" and mean < -band / 2:
        return "red"
    return "none"


@dataclass(frozen=True)
class _Layout:
    """Where the variables and rows of one formulation are."""

    stride: int
    """variables per stage (s, v, a, j [, σ])"""
    rows: int
    """constraint rows per stage (3 gaps, F [, upper, lower])"""


HARD = _Layout(stride=4, rows=4)
SOFT = _Layout(stride=5, rows=6)


class NmpcSolver:
    """The parametric OCP, built once (CasADi `nlpsol`), solved with numbers only.

    Positions are relative to the initial front abscissa (s - s0), so that the conditioning and
    the interior-point initialisation do not depend on where the vehicle is on the road.
    `soft=False` is the OCP with hard position bounds (simple bounds on s_k, the fast path);
    `soft=True` adds the exact-penalty slack on them (the relaxation, never infeasible).
    """

    def __init__(self, params: NmpcParams = NmpcParams(), soft: bool = False) -> None:
        self.params = params
        self.soft = soft
        self.layout = SOFT if soft else HARD
        n = params.n_intervals
        self.n = n
        dt = params.dt_s
        st = self.layout.stride
        nw = st * n + 3
        self.nw = nw
        w = ca.SX.sym("w", nw)
        p = ca.SX.sym("p", 2 * (n + 1) + 7)
        v_ref, a_ref = p[0 : n + 1], p[n + 1 : 2 * n + 2]
        w_v, w_a, w_j, w_s1, w_s2, drag, roll = (p[2 * n + 2 + i] for i in range(7))
        cost = ca.SX(0.0)
        g: list[ca.SX] = []
        eq: list[bool] = []
        kind: list[str] = []
        for k in range(n + 1):
            s, v, a = w[st * k], w[st * k + 1], w[st * k + 2]
            cost += dt * (w_v * (v - v_ref[k]) ** 2 + w_a * (a - a_ref[k]) ** 2)
            force = a + drag * v**2 + roll
            if k == n:
                g.append(force)
                eq.append(False)
                kind.append("F")
                break
            j = w[st * k + 3]
            cost += dt * w_j * j**2
            s1 = s + v * dt + a * dt**2 / 2 + j * dt**3 / 6
            v1 = v + a * dt + j * dt**2 / 2
            a1 = a + j * dt
            g += [w[st * (k + 1)] - s1, w[st * (k + 1) + 1] - v1, w[st * (k + 1) + 2] - a1, force]
            eq += [True, True, True, False]
            kind += ["gap", "gap", "gap", "F"]
            if soft:
                sig = w[st * k + 4]
                cost += dt * (w_s1 * sig + w_s2 * sig**2)
                g += [s1 - sig, s1 + sig]
                eq += [False, False]
                kind += ["hi", "lo"]
        nlp: dict[str, Any] = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts: dict[str, Any] = {"print_time": False}
        if params.solver == "fatrop":
            opts |= {
                "structure_detection": "auto",
                "equality": eq,
                "fatrop": {
                    "print_level": 0,
                    "max_iter": params.max_iter,
                    "tol": params.tol,
                    "mu_init": params.mu_init,
                },
            }
        else:
            opts |= {
                "ipopt": {
                    "print_level": 0,
                    "sb": "yes",
                    "max_iter": params.max_iter,
                    "tol": params.tol,
                    "mu_init": params.mu_init,
                    "warm_start_init_point": "yes",
                    "warm_start_bound_push": 1e-6,
                    "warm_start_mult_bound_push": 1e-6,
                }
            }
        self.solver = ca.nlpsol("nmpc_soft" if soft else "nmpc", params.solver, nlp, opts)
        kinds = np.array(kind)
        self.ng = len(kind)
        self.rows_f = np.flatnonzero(kinds == "F")
        self.rows_hi = np.flatnonzero(kinds == "hi")
        self.rows_lo = np.flatnonzero(kinds == "lo")
        base = st * np.arange(n + 1)
        self.i_s, self.i_v, self.i_a = base, base + 1, base + 2
        self.i_j = base[:-1] + 3
        self.i_sig = base[:-1] + 4 if soft else np.zeros(0, dtype=np.int64)

    def unpack(self, w: FloatArray, s0: float) -> Trajectory:
        """The trajectory held in a primal vector (positions made absolute again)."""
        sigma = w[self.i_sig] if self.soft else np.zeros(self.n)
        return Trajectory(
            s=w[self.i_s] + s0, v=w[self.i_v], a=w[self.i_a], j=w[self.i_j], sigma=sigma
        )

    def pack(self, traj: Trajectory, s0: float) -> FloatArray:
        """A primal vector from a trajectory (positions relative to `s0`)."""
        w = np.zeros(self.nw)
        w[self.i_s], w[self.i_v], w[self.i_a], w[self.i_j] = traj.s - s0, traj.v, traj.a, traj.j
        if self.soft:
            w[self.i_sig] = traj.sigma
        return w

    def solve(
        self,
        *,
        x0: tuple[float, float, float],
        v_ref: FloatArray,
        a_ref: FloatArray,
        bounds: PositionBounds,
        veh: VehicleNumbers,
        mu: float,
        w0: FloatArray,
        lam_x0: FloatArray | None = None,
        lam_g0: FloatArray | None = None,
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """One solve with numbers only (x0 = (s0, v0, a0), `w0` relative to s0); returns
        CasADi's result dict and the solver stats."""
        pr = self.params
        s0 = x0[0]
        lbx = np.full(self.nw, -INF)
        ubx = np.full(self.nw, INF)
        lbx[self.i_v] = 0.0
        ubx[self.i_a] = veh.a_max
        lbx[self.i_j], ubx[self.i_j] = veh.j_min, veh.j_max
        f_lo, f_hi = veh.force_bounds(mu)
        lbg = np.zeros(self.ng)
        ubg = np.zeros(self.ng)
        lbg[self.rows_f], ubg[self.rows_f] = f_lo / veh.mass_kg, f_hi / veh.mass_kg
        lbg[self.rows_f[0]], ubg[self.rows_f[0]] = -INF, INF
        if self.soft:
            lbx[self.i_sig] = 0.0
            lbg[self.rows_hi], ubg[self.rows_hi] = -INF, bounds.s_max[1:] - s0
            lbg[self.rows_lo], ubg[self.rows_lo] = bounds.s_min[1:] - s0, INF
        else:
            lbx[self.i_s[1:]] = bounds.s_min[1:] - s0
            ubx[self.i_s[1:]] = bounds.s_max[1:] - s0
        lbx[:3] = ubx[:3] = (0.0, x0[1], x0[2])
        p = np.concatenate(
            (
                v_ref,
                a_ref,
                (pr.w_v, pr.w_a, pr.w_j, pr.slack_l1, pr.slack_l2),
                (veh.drag_per_mass, veh.roll_accel),
            )
        )
        args: dict[str, Any] = {"x0": w0, "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if lam_x0 is not None and lam_g0 is not None:
            args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
        res = self.solver(**args)
        return res, self.solver.stats()


def shift_trajectory(traj: Trajectory, steps: int, dt: float) -> Trajectory:
    """`traj` advanced by `steps` nodes, extrapolated at the end with zero jerk (the usual
    shifted warm start); a speed reaching 0 stays 0 with a = 0."""
    if steps <= 0:
        return traj
    n = traj.j.shape[0]
    steps = min(steps, n)
    s, v, a = traj.s.copy(), traj.v.copy(), traj.a.copy()
    j, sig = traj.j.copy(), traj.sigma.copy()
    s[: n + 1 - steps], v[: n + 1 - steps], a[: n + 1 - steps] = (
        s[steps:],
        v[steps:],
        a[steps:],
    )
    j[: n - steps], sig[: n - steps] = j[steps:], sig[steps:]
    j[n - steps :] = 0.0
    sig[n - steps :] = 0.0
    for k in range(n - steps, n):
        s[k + 1] = s[k] + v[k] * dt + a[k] * dt**2 / 2
        v[k + 1] = v[k] + a[k] * dt
        a[k + 1] = a[k]
        if v[k + 1] <= 0.0:
            v[k + 1], a[k + 1] = 0.0, 0.0
    return Trajectory(s=s, v=v, a=a, j=j, sigma=sig)


def cold_trajectory(
    x0: tuple[float, float, float], v_ref: FloatArray, s_max: FloatArray, dt: float
) -> Trajectory:
    """A first guess: the reference speeds integrated from x0, kept below s_max."""
    n = v_ref.shape[0] - 1
    v = np.maximum(v_ref, 0.0).astype(np.float64)
    v[0] = x0[1]
    s = x0[0] + np.concatenate(([0.0], np.cumsum((v[:-1] + v[1:]) * dt / 2)))
    s = np.minimum(s, np.where(np.isfinite(s_max), s_max, s))
    s = np.maximum.accumulate(s)
    s[0] = x0[0]
    a = np.gradient(v, dt)
    a[0] = x0[2]
    j = np.clip(np.diff(a) / dt, -1.0, 1.0)
    return Trajectory(s=s, v=v, a=a, j=j, sigma=np.zeros(n))


class NmpcAdvisor:
    """The optimal MTLA for many vehicles: the built solvers, one warm start per vehicle.

    `advise` runs the "State Constraints" block and the MPC block of the paper's scheme
    (OMTLA_scheme) for one vehicle state and the non-optimal MTLA result computed for it. The
    hard-bound OCP is solved first; the soft one (exact penalty) when the constraint generator
    reports a bound the state cannot meet, or when the hard solve fails.
    """

    def __init__(
        self,
        params: NmpcParams = NmpcParams(),
        constraint_params: ConstraintParams | None = None,
    ) -> None:
        self.params = params
        self.constraint_params = constraint_params or ConstraintParams(
            horizon_s=params.horizon_s, dt_s=params.dt_s
        )
        if (
            abs(self.constraint_params.horizon_s - params.horizon_s) > 1e-9
            or abs(self.constraint_params.dt_s - params.dt_s) > 1e-9
        ):
            raise ValueError("constraint_params must use the NMPC's horizon_s and dt_s")
        self.hard = NmpcSolver(params, soft=False)
        self.soft = NmpcSolver(params, soft=True)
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
        """One NMPC decision for `vehicle_id` at time `t_s` (s) from the front abscissa `s_m`
        (m), speed `v_mps` (m/s) and acceleration `a_mps2` (m/s²).

        The reference is the MTLA's (`mtla.reference(horizon, dt)`) unless `v_ref`/`a_ref`
        (N+1 values each) are given; `mu` is the friction for the horizon. Raises ValueError
        on a non-finite or negative-speed state.
        """
        pr = self.params
        n = pr.n_intervals
        t_start = time.perf_counter()
        if not (math.isfinite(s_m) and math.isfinite(v_mps) and math.isfinite(a_mps2)):
            raise ValueError(f"state must be finite, got s={s_m}, v={v_mps}, a={a_mps2}")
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
        if warm is not None and -1e-9 <= t_s - warm.t_s <= pr.max_shift_s + 1e-9:
            steps = round((t_s - warm.t_s) / pr.dt_s)
            guess = shift_trajectory(warm.traj, steps, pr.dt_s)
            duals = (warm.lam_x, warm.lam_g) if steps == 0 else None
        else:
            guess = cold_trajectory(x0, v_ref, bounds.s_max, pr.dt_s)
            duals = None
        needs_soft = any(r.relaxed in ("cannot-stop", "dilemma") for r in bounds.lights)
        attempts = [self.soft] if needs_soft else [self.hard, self.soft]
        failure = ""
        iterations = 0
        traj: Trajectory | None = None
        violation = 0.0
        used: NmpcSolver | None = None
        res: dict[str, Any] = {}
        for solver in attempts:
            w0 = solver.pack(guess, s_m)
            w0[:3] = (0.0, x0[1], x0[2])
            lam = duals if (solver is self.hard and duals is not None) else (None, None)
            try:
                res, stats = solver.solve(
                    x0=x0,
                    v_ref=v_ref,
                    a_ref=a_ref,
                    bounds=bounds,
                    veh=veh,
                    mu=mu,
                    w0=w0,
                    lam_x0=lam[0],
                    lam_g0=lam[1],
                )
            except RuntimeError as exc:
                failure = f"solver raised: {exc}"
                continue
            iterations += int(stats.get("iter_count", 0))
            if not stats.get("success", False):
                failure = f"solver status {stats.get('return_status', '?')}"
                continue
            cand = solver.unpack(np.asarray(res["x"], dtype=np.float64).ravel(), s_m)
            bad, violation = check_trajectory(
                cand, x0=x0, bounds=bounds, veh=veh, mu=mu, dt=pr.dt_s, tol=pr.check_tol
            )
            if bad:
                failure = "violates " + ", ".join(bad)
                continue
            if not solver.soft and violation > pr.position_tol_m:
                failure = f"hard solve left the position bounds by {violation:.2g} m"
                continue
            traj, used, failure = cand, solver, ""
            break
        solve_ms = (time.perf_counter() - t_start) * 1e3
        reason_ok = mtla.reason if mtla is not None else Reason.OK.value
        if traj is None or used is None or solve_ms > pr.deadline_ms:
            reason = Reason.SOLVER_FAILED if traj is None else Reason.DEADLINE
            if traj is not None:
                failure = f"solve took {solve_ms:.2f} ms > deadline {pr.deadline_ms:g} ms"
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
        if violation > pr.position_tol_m:
            log.warning(
                "nmpc %s: position bounds relaxed by %.3f m (infeasible from this state)",
                vehicle_id,
                violation,
            )
        active = mtla is None or mtla.active
        warning: Warning = _warning_from(traj.a, pr, previous_warning) if active else "none"
        keep_duals = pr.solver == "ipopt" and used is self.hard
        self._warm[vehicle_id] = _Warm(
            t_s=t_s,
            traj=traj,
            lam_x=np.asarray(res["lam_x"]).ravel() if keep_duals else None,
            lam_g=np.asarray(res["lam_g"]).ravel() if keep_duals else None,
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
            reason=reason_ok,
            solve_ms=solve_ms,
            warning=warning,
            iterations=iterations,
            position_violation_m=violation if violation > pr.position_tol_m else 0.0,
            soft=used.soft,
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
            bounds=bounds,
            mtla=mtla,
        )
