"""The OCP of the optimal MTLA (paper eq. ProbFormulation), built once, solved many times.

    min  Σ_{k=0..N} dt·[w_v (v_k - v_ref,k)² + w_a (a_k - a_ref,k)²] + Σ_{k<N} dt·w_j j_k²
    s.t. (s, v, a)_{k+1} = exact integration of j_k over dt (s' = v, v' = a, a' = j)
         F_lo <= m a_k + ½ ρ A_f C_d v_k² + m g C_r <= F_hi,   F_lo = max(F_min, -μ m g),
                                                                F_hi = min(F_max,  μ m g)
         s_min,k <= s_k <= s_max,k,  v_k >= 0,  a_k <= a_max,  j_min <= j_k <= j_max

for k = 1..N, N = 60 intervals of dt = 0.1 s (6 s); node 0 is the measured state (fixed). The
dynamics are the exact discretisation of the triple integrator for a jerk held over each
interval; the force balance defines the tyre force F, which is bounded (one row per node).

`NmpcSolver` builds one parametric CasADi `nlpsol` (fatrop with structure detection, or ipopt
for comparison): decision variables ordered stage by stage ``[s_k, v_k, a_k, j_k]`` then
``[s_N, v_N, a_N]``, rows ``[gap_k (3), F_k]`` then ``F_N`` (the layout fatrop's structure
detection needs), parameters ``[v_ref (N+1), a_ref (N+1), w_v, w_a, w_j, drag/m, g C_r]``.
Each solve passes numbers only: the initial state and the position, speed, acceleration, jerk
and force bounds as variable/row bounds, the references and the vehicle numbers as parameters,
and a primal warm start. Positions are relative to s0 (s - s0), so that the conditioning and
the interior-point initialisation do not depend on where the vehicle is on the road.

`check_trajectory` checks a returned trajectory against every constraint (never trust the
solver). Units: m, s, m/s, m/s², m/s³, N.
"""

import math
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
import numpy.typing as npt

from services.advisory.nmpc_constraints import PositionBounds
from services.advisory.nmpc_reach import Limits
from services.contract.scenario import VehicleModel

G_MPS2 = 9.81
INF = math.inf
FloatArray = npt.NDArray[np.float64]
SolverName = Literal["fatrop", "ipopt"]
STRIDE = 4
"""variables per stage: s, v, a, j"""
FAR_M = 1.0e4
"""stands for "no upper position bound" (relative to s0), m; see `NmpcSolver.solve`"""
ROWS_PER_STAGE = 4
"""constraint rows per stage: three gaps and the force"""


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
    solver: SolverName = "fatrop"
    max_iter: int = 100
    tol: float = 1e-4
    """solver tolerance (fatrop `tol`, ipopt `tol`); feasibility is checked separately"""
    mu_init: float = 1e-5
    """initial barrier parameter: small, the shifted warm start is close to the solution
    (measured on the closed loops of `tla bench nmpc`: 2.7 fatrop iterations on average against
    6.3 with fatrop's default 0.1)"""
    cold_mu_init: float = 0.1
    """initial barrier parameter of the cold-start solver (fatrop's default)"""
    bound_push: float = 1e-4
    """how far the initial point is pushed inside its bounds (fatrop `bound_push` and
    `bound_frac`; ipopt `warm_start_bound_push`/`_frac`/`_mult_bound_push`)"""
    deadline_ms: float = 20.0
    """a solve longer than this falls back to the reference (reason `deadline`) [ms]"""
    check_tol: float = 1e-4
    """tolerance of the trajectory check (m, m/s, m/s², m/s³; forces in N/m·this)"""
    warning_window_s: float = 6.0
    """the warning looks at the optimal speed change over this much of the profile [s]"""
    warning_dv_mps: float = 0.3
    """dead band of that speed change [m/s] (the MTLA's `dead_band_mps`)"""
    print_level: int = 0
    """solver output (0: silent)"""
    max_shift_s: float = 1.0
    """warm starts older than this are dropped (cold start) [s]"""

    def __post_init__(self) -> None:
        n = self.horizon_s / self.dt_s
        if not (self.dt_s > 0.0 and self.horizon_s > 0.0 and abs(n - round(n)) < 1e-9):
            raise ValueError(f"horizon_s {self.horizon_s} must be a multiple of dt_s {self.dt_s}")
        for name in ("w_v", "w_a", "w_j"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.w_j <= 0.0:
            raise ValueError("w_j must be > 0 (the problem needs a strictly convex jerk cost)")
        if self.solver not in ("fatrop", "ipopt"):
            raise ValueError(f"solver must be 'fatrop' or 'ipopt', got {self.solver!r}")
        if not (0.0 < self.warning_window_s <= self.horizon_s and self.warning_dv_mps > 0.0):
            raise ValueError("need 0 < warning_window_s <= horizon_s and warning_dv_mps > 0")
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
    """States at the nodes k = 0..N (s [m], v [m/s], a [m/s²]) and the jerk of each interval."""

    s: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray


def check_trajectory(
    traj: Trajectory,
    *,
    x0: tuple[float, float, float],
    bounds: PositionBounds,
    veh: VehicleNumbers,
    mu: float,
    dt: float,
    tol: float,
) -> list[str]:
    """The constraints of the OCP that `traj` violates by more than `tol` (empty: none).

    `tol` applies in m (positions, relative to 1 + |s0|), m/s, m/s², m/s³ and, multiplied by
    the mass, N.
    """
    s, v, a, j = traj.s, traj.v, traj.a, traj.j
    bad: list[str] = []
    if not np.isfinite(np.concatenate((s, v, a, j))).all():
        return ["non-finite values"]
    scale = 1.0 + abs(s[0])
    if max(abs(s[0] - x0[0]) / scale, abs(v[0] - x0[1]), abs(a[0] - x0[2])) > tol:
        bad.append("initial state")
    v0_, a0_ = v[:-1], a[:-1]
    res_s = (s[1:] - s[:-1] - v0_ * dt - a0_ * (dt * dt / 2) - j * (dt**3 / 6)) / scale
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
    f_lo, f_hi = veh.force_bounds(mu)
    force = veh.mass_kg * (a[1:] + veh.drag_per_mass * v[1:] ** 2 + veh.roll_accel)
    f_tol = tol * veh.mass_kg
    if force.min() < f_lo - f_tol or force.max() > f_hi + f_tol:
        bad.append("F_min <= F <= F_max, |F| <= mu m g")
    if (s[1:] - bounds.s_max[1:]).max() > tol or (bounds.s_min[1:] - s[1:]).max() > tol:
        bad.append("s_min <= s <= s_max")
    return bad


@dataclass(frozen=True)
class SolveOutput:
    """What one solve returns: the primal vector (positions relative to s0), the multipliers,
    the solver's success flag, status and iteration count."""

    x: FloatArray
    lam_x: FloatArray
    lam_g: FloatArray
    success: bool
    status: str
    iterations: int


class NmpcSolver:
    """The parametric OCP (see module doc), built once; `solve` takes numbers only."""

    def __init__(self, params: NmpcParams = NmpcParams()) -> None:
        self.params = params
        n = params.n_intervals
        self.n = n
        dt = params.dt_s
        nw = STRIDE * n + 3
        self.nw = nw
        w = ca.SX.sym("w", nw)
        p = ca.SX.sym("p", 2 * (n + 1) + 5)
        v_ref, a_ref = p[0 : n + 1], p[n + 1 : 2 * n + 2]
        w_v, w_a, w_j, drag, roll = (p[2 * n + 2 + i] for i in range(5))
        cost = ca.SX(0.0)
        g: list[ca.SX] = []
        eq: list[bool] = []
        for k in range(n + 1):
            s, v, a = w[STRIDE * k], w[STRIDE * k + 1], w[STRIDE * k + 2]
            cost += dt * (w_v * (v - v_ref[k]) ** 2 + w_a * (a - a_ref[k]) ** 2)
            force = a + drag * v**2 + roll
            if k == n:
                g.append(force)
                eq.append(False)
                break
            j = w[STRIDE * k + 3]
            cost += dt * w_j * j**2
            nxt = STRIDE * (k + 1)
            g += [
                w[nxt] - (s + v * dt + a * dt**2 / 2 + j * dt**3 / 6),
                w[nxt + 1] - (v + a * dt + j * dt**2 / 2),
                w[nxt + 2] - (a + j * dt),
                force,
            ]
            eq += [True, True, True, False]
        nlp: dict[str, Any] = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts: dict[str, Any] = {"print_time": False}
        if params.solver == "fatrop":
            opts |= {
                "structure_detection": "auto",
                "equality": eq,
                "fatrop": {
                    "print_level": params.print_level,
                    "max_iter": params.max_iter,
                    "tol": params.tol,
                    "mu_init": params.mu_init,
                    "bound_push": params.bound_push,
                    "bound_frac": params.bound_push,
                },
            }
        else:
            opts |= {
                "ipopt": {
                    "print_level": params.print_level,
                    "sb": "yes",
                    "max_iter": params.max_iter,
                    "tol": params.tol,
                    "mu_init": params.mu_init,
                    "warm_start_init_point": "yes",
                    "warm_start_bound_push": params.bound_push,
                    "warm_start_bound_frac": params.bound_push,
                    "warm_start_mult_bound_push": params.bound_push,
                }
            }
        self.solver = ca.nlpsol("nmpc", params.solver, nlp, opts)
        self.ng = len(eq)
        self.rows_f = np.flatnonzero(~np.array(eq))
        base = STRIDE * np.arange(n + 1)
        self.i_s, self.i_v, self.i_a = base, base + 1, base + 2
        self.i_j = base[:-1] + 3
        # Zero-copy evaluation: CasADi reads the inputs from and writes the outputs into these
        # arrays (a `FunctionBuffer`), which saves the conversions of a keyword call.
        self._x0 = np.zeros(nw)
        self._p = np.zeros(2 * (n + 1) + 5)
        self._lbx = np.zeros(nw)
        self._ubx = np.zeros(nw)
        self._lbg = np.zeros(self.ng)
        self._ubg = np.zeros(self.ng)
        self._lam_x0 = np.zeros(nw)
        self._lam_g0 = np.zeros(self.ng)
        self._x = np.zeros(nw)
        self._lam_x = np.zeros(nw)
        self._lam_g = np.zeros(self.ng)
        self._buffer, self._trigger = self.solver.buffer()
        inputs = (
            self._x0,
            self._p,
            self._lbx,
            self._ubx,
            self._lbg,
            self._ubg,
            self._lam_x0,
            self._lam_g0,
        )
        # (CasADi 3.8.2's stub asks for a byte size; the runtime takes it from the buffer.)
        for i, arr in enumerate(inputs):
            self._buffer.set_arg(i, arr.data)  # type: ignore[call-arg]
        for i, arr in ((0, self._x), (3, self._lam_x), (4, self._lam_g)):
            self._buffer.set_res(i, arr.data)  # type: ignore[call-arg]

    def unpack(self, w: FloatArray, s0: float) -> Trajectory:
        """The trajectory held in a primal vector (positions made absolute again)."""
        return Trajectory(s=w[self.i_s] + s0, v=w[self.i_v], a=w[self.i_a], j=w[self.i_j])

    def pack(self, traj: Trajectory, s0: float) -> FloatArray:
        """A primal vector from a trajectory (positions relative to `s0`)."""
        w = np.empty(self.nw)
        w[self.i_s], w[self.i_v], w[self.i_a], w[self.i_j] = traj.s - s0, traj.v, traj.a, traj.j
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
    ) -> SolveOutput:
        """One solve with numbers only (x0 = (s0, v0, a0), `w0` relative to s0).

        Not thread-safe (one set of buffers per solver). Raises RuntimeError if CasADi does.
        """
        pr = self.params
        n = self.n
        s0 = x0[0]
        lbx, ubx = self._lbx, self._ubx
        lbx.fill(-INF)
        ubx.fill(INF)
        lbx[self.i_v] = 0.0
        ubx[self.i_a] = veh.a_max
        lbx[self.i_j], ubx[self.i_j] = veh.j_min, veh.j_max
        lbx[self.i_s[1:]] = bounds.s_min[1:] - s0
        # Always finite: fatrop (CasADi 3.8.2) loses its options (mu_init, tol) for good after
        # a solve whose set of inequalities differs from the previous one, and a bound with
        # both sides infinite is dropped from that set.
        ubx[self.i_s[1:]] = np.minimum(bounds.s_max[1:] - s0, FAR_M)
        lbx[:3] = ubx[:3] = (0.0, x0[1], x0[2])
        f_lo, f_hi = veh.force_bounds(mu)
        lbg, ubg = self._lbg, self._ubg
        lbg.fill(0.0)
        ubg.fill(0.0)
        lbg[self.rows_f], ubg[self.rows_f] = f_lo / veh.mass_kg, f_hi / veh.mass_kg
        lbg[self.rows_f[0]], ubg[self.rows_f[0]] = -INF, INF
        p = self._p
        p[: n + 1] = v_ref
        p[n + 1 : 2 * n + 2] = a_ref
        p[2 * n + 2 :] = (pr.w_v, pr.w_a, pr.w_j, veh.drag_per_mass, veh.roll_accel)
        self._x0[:] = w0
        if lam_x0 is not None and lam_g0 is not None:
            self._lam_x0[:] = lam_x0
            self._lam_g0[:] = lam_g0
        else:
            self._lam_x0.fill(0.0)
            self._lam_g0.fill(0.0)
        self._trigger()
        stats = self._buffer.stats()
        return SolveOutput(
            x=self._x.copy(),
            lam_x=self._lam_x.copy(),
            lam_g=self._lam_g.copy(),
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "?")),
            iterations=int(stats.get("iter_count", 0)),
        )


def shift_trajectory(traj: Trajectory, steps: int, dt: float) -> Trajectory:
    """`traj` advanced by `steps` nodes, extrapolated at the end with zero jerk (the usual
    shifted warm start); a speed reaching 0 stays 0 with a = 0."""
    if steps <= 0:
        return traj
    n = traj.j.shape[0]
    steps = min(steps, n)
    s, v, a, j = traj.s.copy(), traj.v.copy(), traj.a.copy(), traj.j.copy()
    keep = n + 1 - steps
    s[:keep], v[:keep], a[:keep] = s[steps:], v[steps:], a[steps:]
    j[: n - steps] = j[steps:]
    j[n - steps :] = 0.0
    for k in range(n - steps, n):
        s[k + 1] = s[k] + v[k] * dt + a[k] * dt**2 / 2
        v[k + 1] = v[k] + a[k] * dt
        a[k + 1] = a[k]
        if v[k + 1] <= 0.0:
            v[k + 1], a[k + 1] = 0.0, 0.0
    return Trajectory(s=s, v=v, a=a, j=j)


def shift_block(values: FloatArray, steps: int, stride: int) -> FloatArray:
    """A stage-ordered vector of N stages of `stride` entries and a shorter final block (primal
    duals `lam_x`: `STRIDE` per stage; row duals `lam_g`: `ROWS_PER_STAGE`) advanced by `steps`
    stages; the vacated stages repeat the last one, the final block stays."""
    if steps <= 0:
        return values.copy()
    n_final = values.shape[0] % stride
    n = (values.shape[0] - n_final) // stride
    steps = min(steps, n)
    stages = values[: n * stride].reshape(n, stride)
    out_stages = np.concatenate((stages[steps:], np.repeat(stages[-1:], steps, axis=0)))
    return np.concatenate((out_stages.ravel(), values[n * stride :]))


def cold_trajectory(
    x0: tuple[float, float, float], v_ref: FloatArray, s_max: FloatArray, dt: float
) -> Trajectory:
    """A first guess: the reference speeds integrated from x0, kept below s_max."""
    v = np.maximum(v_ref, 0.0).astype(np.float64)
    v[0] = x0[1]
    s = x0[0] + np.concatenate(([0.0], np.cumsum((v[:-1] + v[1:]) * dt / 2)))
    s = np.maximum.accumulate(np.minimum(s, np.where(np.isfinite(s_max), s_max, s)))
    s[0] = x0[0]
    a = np.gradient(v, dt)
    a[0] = x0[2]
    j = np.clip(np.diff(a) / dt, -1.0, 1.0)
    return Trajectory(s=s, v=v, a=a, j=j)
