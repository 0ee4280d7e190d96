"""Position constraints of the optimal MTLA: s_min(t_k) <= s(t_k) <= s_max(t_k) (pure, no CasADi).

Implements the "State Constraints" block of the paper (flow charts FlowChart_SC_1..4, eq.
constr_inter) for the lights within the NMPC horizon, at the nodes t_k = t0 + k·dt,
k = 0..N. Per light (FlowChart_SC_2):

- **Red Check** (FlowChart_SC_3), the light is red now: if the phase shift (the start of the next
  green) is at or after the end of the horizon, the vehicle stays before the stop line for the
  whole horizon; otherwise it may be beyond the line only after the shift.
- **Green Check** (FlowChart_SC_4), the light is green now: if the shift (green -> red) is later
  than the end of the horizon, the vehicle may be before or beyond; otherwise, if the MTLA cannot
  pass light i (N_green < i) or passes it in a later green (N_pass > 1), the vehicle must be
  before the line after the shift, else beyond it.
- **Range Intersection** (FlowChart_SC_1, eq. constr_inter): the per-light ranges are
  intersected node by node.

"Before the line" is s <= s_stop and "beyond it" is s >= s_stop, s being the front of the vehicle
(paper, hyp. 1); a bound that does not apply is -inf / +inf. Node 0 is the measured state (fixed
in the OCP) and is never bounded.

Choices where the paper is silent (each one tested):

- *Phases and margin.* Only green is green; yellow, red, dark and unknown count as red (paper,
  hyp. 3). A light that is `stale` or has no events is treated as red for the whole horizon (the
  vehicle must stay before it). Every green window is shrunk by `time_margin_s` at both ends, the
  same margin as the non-optimal MTLA (`MtlaParams.time_margin_s`): the margin before a green
  counts as red (Red Check) and the shift of a Green Check is the shrunk end. With uncertain
  timing a green starts at the latest possible end of the phase before (max_end, else
  likely_end, else min_end) and ends at its earliest end (min_end, else likely_end, else
  max_end); consecutive greens are one window; events after an open-ended phase are ignored.
- *Which lights.* The first `max_lights` (2, as the paper argues for a 6 s horizon) stop lines at
  or ahead of the front (s_stop >= s0); a stop line behind the front is passed.
- *Discretisation, on the safe side.* "Before until t_open" bounds every node whose preceding
  interval still overlaps the red (t_k < t_open + dt), so that the line is crossed only after
  t_open even between nodes; "beyond after t_close" bounds every node whose following interval
  reaches t_close (t_k > t_close - dt), so that the line is crossed no later than t_close.
- *Second shift in the horizon* (greens or reds shorter than the horizon; the paper assumes at
  most one shift per light): after a Red Check's opening, the end of that green is handled by the
  Green Check rule (beyond after it if the MTLA passes the light in that green, else before the
  line throughout); after a Green Check's "before" the next opening frees the bound again.
- *N_green and N_pass.* The MTLA lists the lights it passes on green, in order
  (`MtlaResult.targets`, `n_green` of them). "N_green < i" is read as: light i is not among the
  first `n_green` targets; the green it is passed in is the one of our windows that the target's
  green window (same margin, same clock) overlaps; N_pass = 1 means the current green. No MTLA
  result (None) means it passes nothing.
- *Infeasible bounds (relaxation by design).* Given the state (v0, a0) and the kinematic limits
  of the OCP, two witness trajectories of the OCP's own discrete model are computed
  (`nmpc_reach.stop_witness`, the fastest stop, and `go_witness`, the fastest progress); they
  decide what can still be done. A Green Check whose shift lies in the horizon takes the first
  feasible of: the flow chart's decision; if it was "beyond after t_close": beyond after the
  unshrunk end of green (``relaxed="late-pass"``), else before the line (``"cannot-reach"``, as
  if N_pass > 1); if it was "before after t_close" and the vehicle cannot come to rest before
  the line: beyond after t_close, else after the unshrunk end (``"cannot-stop"``, the dilemma
  zone: too close to stop, close enough to clear). When none is feasible the decision stands
  (``"dilemma"``). A red the vehicle cannot respect is never turned into running it
  (``"cannot-stop"`` is reported). Last, any bound that still contradicts a witness is moved to
  it (s_max up to the fastest stop + `RELAX_M`, s_min down to the fastest progress - `RELAX_M`):
  the vehicle stops as early as it physically can (`PositionBounds.relaxed`). Each kind of
  bound alone is then met by a witness, so a position bound does not make the OCP infeasible;
  only contradictory bounds of two lights at once (must clear one, cannot stop for the next,
  lights a few metres apart) could remain, and the solve would fail and fall back. The
  witnesses are computed only when a bound can matter (a "beyond" bound, or a "before" bound
  within the farthest reach of the horizon), so free roads pay nothing for them.
- *Empty intersection* (s_min > s_max at a node, i.e. inconsistent decisions for two lights):
  the upper bound wins (s_min is dropped at that node): never force the vehicle across a line.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from services.advisory.nmpc_reach import (
    Limits,
    Witness,
    go_witness,
    max_progress_m,
    stop_distance_m,
    stop_witness,
)
from services.contract.models import MovementEvent, SignalState

INF = math.inf
TIME_EPS_S = 1e-9
"""Tolerance when comparing node times with phase shifts, s."""

FloatArray = npt.NDArray[np.float64]
Check = Literal["red", "green", "stale"]
Rule = Literal[
    "free",
    "before",
    "before-until",
    "beyond-after",
    "before-after",
    "window",
]
Relaxed = Literal["late-pass", "cannot-reach", "cannot-stop", "dilemma"]
RELAX_M = 0.02
"""How far past a witness a relaxed bound is put, m (keeps the feasible set's interior)."""


class PlannedPassLike(Protocol):
    """What the constraints read of an MTLA `PlannedPass` (see `services.advisory.mtla`)."""

    @property
    def signal_id(self) -> str: ...
    @property
    def window(self) -> tuple[float, float]: ...


class MtlaPlanLike(Protocol):
    """What the constraints read of an `MtlaResult`: N_green and the passes it plans."""

    @property
    def n_green(self) -> int: ...
    @property
    def targets(self) -> Sequence[PlannedPassLike]: ...


@dataclass(frozen=True, slots=True)
class ConstraintParams:
    """Parameters of the state-constraint generator."""

    horizon_s: float = 6.0
    """prediction horizon t_f, s (paper: 6 s)"""
    dt_s: float = 0.1
    """node spacing, s (the control period)"""
    max_lights: int = 2
    """lights considered (paper: two within a 6 s horizon)"""
    time_margin_s: float = 1.5
    """green windows shrunk at both ends, s (same as `MtlaParams.time_margin_s`)"""

    def __post_init__(self) -> None:
        if not (self.horizon_s > 0.0 and self.dt_s > 0.0):
            raise ValueError(f"horizon_s and dt_s must be > 0, got {self.horizon_s}, {self.dt_s}")
        n = self.horizon_s / self.dt_s
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"horizon_s {self.horizon_s} is not a multiple of dt_s {self.dt_s}")
        if self.max_lights < 1:
            raise ValueError(f"max_lights must be >= 1, got {self.max_lights}")
        if self.time_margin_s < 0.0:
            raise ValueError(f"time_margin_s must be >= 0, got {self.time_margin_s}")

    @property
    def n_intervals(self) -> int:
        """Number of intervals N of the horizon."""
        return round(self.horizon_s / self.dt_s)


@dataclass(frozen=True, slots=True)
class LightConstraint:
    """One light's contribution (output of the "i-th TL State Constraints" block).

    The vehicle must be before the line (s <= s_stop) at the nodes with
    ``before_from <= t_k < before_until`` and beyond it (s >= s_stop) at the nodes with
    ``t_k >= beyond_from`` (node selection on the safe side, see the module doc).
    """

    signal_id: str
    index: int
    """i: 1 for the first light ahead"""
    s_stop_m: float
    check: Check
    rule: Rule
    t_shift_s: float
    """the phase shift the rule is about (inf if none is known)"""
    before_from_s: float
    before_until_s: float
    beyond_from_s: float
    relaxed: Relaxed | None = None


@dataclass(frozen=True, slots=True)
class PositionBounds:
    """s_min(t_k), s_max(t_k) for k = 0..N (m), the node times t_k (s) and the per-light rules."""

    t_s: FloatArray
    s_min: FloatArray
    s_max: FloatArray
    lights: tuple[LightConstraint, ...]
    relaxed: bool = False
    """True if a bound was moved to a witness (it could not be met from this state)"""


@dataclass(frozen=True, slots=True)
class _Timing:
    """A light's state at t0: open now?, and its shrunk green windows [lo, hi) in order."""

    stale: bool
    windows: tuple[tuple[float, float], ...]


def _latest_end(ev: MovementEvent) -> float:
    for x in (ev.max_end, ev.likely_end, ev.min_end):
        if x is not None:
            return x
    return INF


def _earliest_end(ev: MovementEvent) -> float:
    for x in (ev.min_end, ev.likely_end, ev.max_end):
        if x is not None:
            return x
    return INF


def green_windows(state: SignalState, margin_s: float) -> tuple[tuple[float, float], ...]:
    """Shrunk green windows [start + margin, end - margin) of `state`, in time order, s.

    Empty windows (a green shorter than twice the margin) are dropped; a green with no known
    start (the current phase, start None) starts at -inf, one with no known end ends at +inf.
    """
    raw: list[tuple[float, float]] = []
    prev_late = -INF
    for ev in state.events:
        if ev.state == "green":
            start = ev.start if ev.start is not None else prev_late
            start = max(start, prev_late)
            end = _earliest_end(ev)
            if raw and abs(raw[-1][1] - start) <= 1e-6:
                raw[-1] = (raw[-1][0], end)
            elif end > start:
                raw.append((start, end))
        prev_late = _latest_end(ev)
        if prev_late == INF:
            break
    out = []
    for a, b in raw:
        lo, hi = a + margin_s, b - margin_s
        if hi > lo:
            out.append((lo, hi))
    return tuple(out)


def _timing(state: SignalState, margin_s: float) -> _Timing:
    if state.stale or not state.events:
        return _Timing(True, ())
    return _Timing(False, green_windows(state, margin_s))


def _overlaps(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return a[0] < b[1] - 1e-6 and b[0] < a[1] - 1e-6


def _planned_window(
    signal_id: str, plan: MtlaPlanLike | None, windows: Sequence[tuple[float, float]]
) -> int | None:
    """Index into `windows` of the green the MTLA passes this light in, or None."""
    if plan is None:
        return None
    for target in list(plan.targets)[: max(plan.n_green, 0)]:
        if target.signal_id == signal_id:
            for n, w in enumerate(windows):
                if _overlaps((float(target.window[0]), float(target.window[1])), w):
                    return n
            return None
    return None


def _light_rule(
    signal_id: str,
    index: int,
    s_stop: float,
    *,
    timing: _Timing,
    plan: MtlaPlanLike | None,
    t0: float,
    horizon_end: float,
) -> LightConstraint:
    """Red Check / Green Check of one light (FlowChart_SC_2..4), before any relaxation."""
    if timing.stale:
        return LightConstraint(signal_id, index, s_stop, "stale", "before", INF, -INF, INF, INF)
    windows = [w for w in timing.windows if w[1] > t0 + TIME_EPS_S]
    planned = _planned_window(signal_id, plan, windows)
    if windows and windows[0][0] <= t0 + TIME_EPS_S:
        # Green Check: open now, the shift is the (shrunk) end of this green.
        t_close = windows[0][1]
        if t_close > horizon_end + TIME_EPS_S:
            return LightConstraint(
                signal_id, index, s_stop, "green", "free", t_close, INF, INF, INF
            )
        if planned == 0:
            return LightConstraint(
                signal_id, index, s_stop, "green", "beyond-after", t_close, INF, INF, t_close
            )
        t_reopen = windows[1][0] if len(windows) > 1 else INF
        return LightConstraint(
            signal_id, index, s_stop, "green", "before-after", t_close, t_close, t_reopen, INF
        )
    # Red Check: closed now, the shift is the (shrunk) start of the next green.
    t_open = windows[0][0] if windows else INF
    if t_open >= horizon_end - TIME_EPS_S:
        return LightConstraint(signal_id, index, s_stop, "red", "before", t_open, -INF, INF, INF)
    t_close = windows[0][1]
    if t_close > horizon_end + TIME_EPS_S:
        return LightConstraint(
            signal_id, index, s_stop, "red", "before-until", t_open, -INF, t_open, INF
        )
    # The green that opens also closes inside the horizon (extension, see module doc).
    if planned == 0:
        return LightConstraint(
            signal_id, index, s_stop, "red", "window", t_open, -INF, t_open, t_close
        )
    return LightConstraint(signal_id, index, s_stop, "red", "before", t_open, -INF, INF, INF)


@dataclass(frozen=True, slots=True)
class Reach:
    """What the state (s0, v0, a0) can still do over the horizon: the fastest stop and the
    fastest progress at the nodes (absolute positions, m) and the distance the fastest stop
    still needs after the horizon (m)."""

    s_lo: FloatArray
    s_hi: FloatArray
    rest_m: float


def reach_of(
    s0: float, v0: float, a0: float, lim: Limits, params: ConstraintParams
) -> Reach | None:
    """The witnesses of `nmpc_reach` for this state, or None if the state has no stop witness
    (outside the set of `project_accel`)."""
    n, dt = params.n_intervals, params.dt_s
    stop: Witness | None = stop_witness(v0, a0, lim, dt, n)
    if stop is None:
        return None
    go = go_witness(v0, a0, lim, dt, n)
    rest = stop_distance_m(max(float(stop.v[-1]), 0.0), float(stop.a[-1]), lim)
    return Reach(s0 + stop.s, s0 + go.s, rest)


def _relax(
    rule: LightConstraint, *, reach: Reach, t: FloatArray, params: ConstraintParams
) -> LightConstraint:
    """Change a decision the state cannot honour (see module doc)."""
    dt = params.dt_s
    horizon_end = float(t[-1])

    def reachable_by(t_pass: float) -> bool:
        idx = np.flatnonzero(t > t_pass - dt + TIME_EPS_S)
        return idx.size == 0 or bool(reach.s_hi[idx[0]] >= rule.s_stop_m)

    def stays_before(t_until: float) -> bool:
        mask = t < t_until + dt - TIME_EPS_S
        mask[0] = False
        if np.any(reach.s_lo[mask] > rule.s_stop_m):
            return False
        return t_until <= horizon_end or float(reach.s_lo[-1]) + reach.rest_m <= rule.s_stop_m

    def changed(
        rule_: Rule, before: tuple[float, float], beyond: float, why: Relaxed
    ) -> LightConstraint:
        return LightConstraint(
            rule.signal_id,
            rule.index,
            rule.s_stop_m,
            rule.check,
            rule_,
            rule.t_shift_s,
            before[0],
            before[1],
            beyond,
            why,
        )

    t_raw_end = rule.t_shift_s + params.time_margin_s
    if rule.rule == "beyond-after" and not reachable_by(rule.beyond_from_s):
        if reachable_by(t_raw_end):
            return changed("beyond-after", (INF, INF), t_raw_end, "late-pass")
        if stays_before(INF):
            return changed("before-after", (rule.t_shift_s, INF), INF, "cannot-reach")
        return changed("beyond-after", (INF, INF), t_raw_end, "dilemma")
    if rule.rule == "before-after" and not stays_before(rule.before_until_s):
        for t_pass in (rule.t_shift_s, t_raw_end):
            if reachable_by(t_pass):
                return changed("beyond-after", (INF, INF), t_pass, "cannot-stop")
        return changed(
            rule.rule, (rule.before_from_s, rule.before_until_s), rule.beyond_from_s, "dilemma"
        )
    if rule.rule == "window" and not reachable_by(rule.beyond_from_s):
        why: Relaxed = "cannot-reach" if stays_before(INF) else "cannot-stop"
        return changed("before", (-INF, INF), INF, why)
    if rule.rule in ("before", "before-until", "window") and not stays_before(rule.before_until_s):
        return changed(
            rule.rule, (rule.before_from_s, rule.before_until_s), rule.beyond_from_s, "cannot-stop"
        )
    return rule


def lights_ahead(signals: Sequence[SignalState], s0: float, max_lights: int) -> list[SignalState]:
    """The first `max_lights` signals whose stop line is at or ahead of the front `s0`."""
    ahead = sorted((sig for sig in signals if sig.s_m >= s0), key=lambda sig: sig.s_m)
    return ahead[:max_lights]


def light_constraints(
    signals: Sequence[SignalState],
    plan: MtlaPlanLike | None,
    s0: float,
    t0: float,
    *,
    params: ConstraintParams = ConstraintParams(),
    reach: Reach | None = None,
) -> tuple[LightConstraint, ...]:
    """The rule of each light within the horizon (FlowChart_SC_2 for i = 1, 2); with `reach`
    (the state's witnesses, `reach_of`) infeasible decisions are changed (module doc)."""
    t = node_times(t0, params)
    horizon_end = float(t[-1])
    out = []
    for i, sig in enumerate(lights_ahead(signals, s0, params.max_lights), start=1):
        rule = _light_rule(
            sig.signal_id,
            i,
            sig.s_m,
            timing=_timing(sig, params.time_margin_s),
            plan=plan,
            t0=t0,
            horizon_end=horizon_end,
        )
        if reach is not None:
            rule = _relax(rule, reach=reach, t=t, params=params)
        out.append(rule)
    return tuple(out)


def node_times(t0: float, params: ConstraintParams) -> FloatArray:
    """t_k = t0 + k·dt for k = 0..N, s."""
    return t0 + params.dt_s * np.arange(params.n_intervals + 1, dtype=np.float64)


def light_range(rule: LightConstraint, t: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """[s_min,i(t_k), s_max,i(t_k)] of one light at the nodes `t` (node 0 unbounded)."""
    s_min = np.full(t.shape, -INF)
    s_max = np.full(t.shape, INF)
    before = (t >= rule.before_from_s - TIME_EPS_S) & (t < rule.before_until_s + dt - TIME_EPS_S)
    beyond = t > rule.beyond_from_s - dt + TIME_EPS_S
    s_max[before] = rule.s_stop_m
    s_min[beyond] = rule.s_stop_m
    s_min[0], s_max[0] = -INF, INF
    return s_min, s_max


def intersect(
    ranges: Sequence[tuple[FloatArray, FloatArray]], n_nodes: int
) -> tuple[FloatArray, FloatArray]:
    """eq. constr_inter: node-wise intersection of the per-light ranges; where it is empty the
    upper bound wins (see module doc)."""
    s_min = np.full(n_nodes, -INF)
    s_max = np.full(n_nodes, INF)
    for lo, hi in ranges:
        np.maximum(s_min, lo, out=s_min)
        np.minimum(s_max, hi, out=s_max)
    empty = s_min > s_max
    s_min[empty] = -INF
    return s_min, s_max


def position_bounds(
    signals: Sequence[SignalState],
    plan: MtlaPlanLike | None,
    s0: float,
    t0: float,
    *,
    params: ConstraintParams = ConstraintParams(),
    state: tuple[float, float] | None = None,
    limits: Limits | None = None,
) -> PositionBounds:
    """The "State Constraints" block (FlowChart_SC_1): per-light rules, then eq. constr_inter.

    `signals` are the lights of the vehicle's road (any order), `plan` the non-optimal MTLA's
    result for this state (its `n_green` and `targets`), `s0` the front abscissa (m), `t0` the
    time of the state (s, the clock of the signal timing). With `state` = (v0, a0) (m/s, m/s²)
    and `limits`, infeasible decisions and bounds are relaxed as the module doc describes.
    """
    t = node_times(t0, params)
    rules = light_constraints(signals, plan, s0, t0, params=params)
    reach = None
    if state is not None and limits is not None and _may_bind(rules, s0, state, limits, params):
        reach = reach_of(s0, state[0], state[1], limits, params)
        if reach is not None:
            rules = tuple(_relax(r, reach=reach, t=t, params=params) for r in rules)
    s_min, s_max = intersect([light_range(r, t, params.dt_s) for r in rules], t.shape[0])
    relaxed = False
    if reach is not None:
        over = reach.s_lo > s_max
        over[0] = False
        if over.any():
            s_max[over] = reach.s_lo[over] + RELAX_M
            relaxed = True
        under = reach.s_hi < s_min
        under[0] = False
        if under.any():
            s_min[under] = reach.s_hi[under] - RELAX_M
            relaxed = True
        empty = s_min > s_max
        s_min[empty] = -INF
    return PositionBounds(t, s_min, s_max, rules, relaxed)


def _may_bind(
    rules: Sequence[LightConstraint],
    s0: float,
    state: tuple[float, float],
    lim: Limits,
    params: ConstraintParams,
) -> bool:
    """False when no rule can matter within the horizon: every light is free, or has only a
    "before" bound and lies beyond the farthest reach (the witnesses are then not needed)."""
    reach_m = max_progress_m(state[0], state[1], params.horizon_s, lim)
    for r in rules:
        if r.beyond_from_s < INF:
            return True
        if r.before_from_s < INF and r.s_stop_m - s0 <= reach_m + 1.0:
            return True
    return False
