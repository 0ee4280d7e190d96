"""The non-optimal Multiple Traffic Light Advisor (paper flow charts MTL_FC, MTL_FC_Green,
MTL_FC_Red): one decision for a vehicle at abscissa s, speed v, time t.

Flow (paper, "MTLA Algorithm Steps"):
1. *Localization* is the caller's job (s is given).
2. *Activation Check*: active when the first light ahead is within `horizon_m` (500 m), or when
   the previous result was active and a light is still ahead (latch: "once active, always
   active until the last light is passed"). The latch is the only thing taken from `previous`
   besides the hysteresis inputs below; pass None when the vehicle changed road.
3. For light i = 1..4 ahead, and green j = 1, 2 (only j = 1 when red now: "Red Check"):
   *Velocity Range Definition* (UAM to the first light, eq. MUA; UAM+CSM to the i-th, eqs.
   MUAC_eq/MUAC_i1min): the target speeds v_req,i whose arrival lies in the green window;
   *Intersection Check* (eq. VminInters): v_adm,i = v_req,i ∩ v_adm,i-1, with
   v_adm,0 = [v_min_road, v_limit]; empty -> next j;
   *Actual Velocity Check* (AVC): v in v_adm,i -> no manoeuvre needed for this light;
   else the *Acceleration/Deceleration Manoeuvre Check* (AMC): some v_t in v_adm,i must be
   reachable at the first stop line with |a| within the comfort limit and within
   `friction_safety`·μ·g (μ the lowest over [s, s_1]); v_adm,i is restricted to those; fails ->
   next j. A light none of whose greens passes ends the loop; the last stored v_adm is the
   advice.
4. v_ref is the point of the final v_adm chosen by `v_ref_choice`; a_ref is the UAM acceleration
   reaching it at the first stop line; the warning is green (v_ref > v), red (v_ref < v), or none
   when v itself is admissible for every planned light (AVC passes) or there is no advice.

Choices where the paper is silent (issue 3 (a)-(e); each is tested):
(a) every green window is shrunk by `time_margin_s` (1.5 s) at both ends (see `windows.py`);
    a plan's arrival at each stop line is therefore inside the shrunk window (arrival time is
    monotone in v_t and v_adm is the intersection of every planned light's v_req).
(b) `v_ref_choice="feasibility"` (default, the paper's "Best Feasibility"): the admissible speed
    closest to v; "efficiency": the highest. Either is taken `v_ref_inset_mps` inside the interval
    (at most half its width), so that a driver following it ends inside, not on the edge.
(c) first light impossible in every green considered: a red warning, reason `no-feasible`,
    v_ref = 0 and a_ref = -v^2 / (2 d) (the uniform deceleration that halts at the stop point
    d = l_1 - `stop_gap_m`, so that the front stops before the line, not on it; within the gap:
    the larger of the comfortable deceleration and v^2 / (2 l_1)), never more than friction
    allows (`friction_safety`·μ·g). It may exceed the comfort limit when
    the driver is already late. *Committed vehicle*: if stopping would need more than the
    comfortable deceleration and, at its current speed, the vehicle clears the line before the
    current green ends (unshrunk; the margin is what is eaten), it is committed (dilemma zone,
    paper hyp. 1): no warning, v_ref = v, a_ref = 0, no planned pass, reason `ok` — asking for a
    hard stop it does not need would be the "last-second braking" the paper avoids.
(d) hysteresis, at 10 Hz, none of which delays a change needed to avoid a red crossing:
    - a plan through a light keeps its green window from the previous result ("kept") or is new.
      A kept plan needs a non-empty v_adm within the full AMC limits. A new plan needs v_adm at
      least `entry_width_mps` wide and its manoeuvre within `entry_factor` (90 %) of the limits,
      so a plan on the edge of feasibility (noise in v, a limit just reached) does not flip on and
      off. Not adopting a marginal new plan is safe (the others stand); dropping an infeasible
      plan is never delayed. (The width is waived at the first light when the highest speed
      reachable there is what bounds v_adm — a slow vehicle close to the line, e.g. standing
      at it when the light turns green — or it would never be told to go.);
    - a warning turns off only when v is `dead_band_mps` inside v_adm (at most the inset); until
      then, while v is admissible, the previous warning is kept with v_ref the inset point, if
      that still points the same way (else the warning goes off);
    - a warning turns on (from none, or on the first call) as soon as v leaves v_adm, unless
      |v_ref - v| <= `warn_band_mps` (1 m/s) *and* keeping v still reaches every planned light
      inside its unshrunk green window (only the margin is being eaten, no red is crossed). Then
      the warning stays none while v_ref, a_ref and the targets still carry the exact plan — the
      "none when v is admissible" rule is relaxed only in this case, which is what stops a
      measured speed that wanders around the edge of v_adm from blinking the warning;
    - `previous` counts for hysteresis only if at most `hysteresis_max_age_s` older than t.
(e) a light whose SPaT is stale or unknown gets no plan through it; if it is the first light the
    result is warning none, reason `stale-spat`, no v_ref.
(f) the plan ends at the last light it can pass; the next light may well be red when the
    vehicle gets there, so v_adm is capped to the speed from which the vehicle can still stop
    before it with the comfortable deceleration (and friction): ``sqrt(2 d (gap - stop_gap_m))``
    — unless that empties v_adm (lights a few metres apart), where the paper's plan stands.
Also: the minimum speed a plan may target is ``max(min_pass_speed_mps, min(v_min_road,
v_limit))``; at the first light it is lowered to the highest speed reachable there (a vehicle
starting from the stop line cannot reach 20 km/h in 3 m, but must still be told to go). Speed
limits are the lowest over each stretch; open-ended greens are clipped to `window_cap_s` (1 h).
"""

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Literal

import numpy as np

from services.advisory.corridor import Corridor
from services.advisory.profiles import target_speed_for_time
from services.advisory.windows import WindowsAt, windows_at
from services.contract import Advisory, Reason, Target

__all__ = ["G_MPS2", "Corridor", "MtlaParams", "MtlaResult", "PlannedPass", "advise_mtla"]

G_MPS2 = 9.81
"""Gravitational acceleration, m/s^2."""

INF = math.inf
WarningColour = Literal["green", "red", "none"]


@dataclass(frozen=True)
class MtlaParams:
    """Parameters of the non-optimal MTLA (SI units). Defaults follow the paper where it says."""

    horizon_m: float = 500.0
    """Activation Check horizon: a light within this distance activates the advice, m (paper)."""
    max_lights: int = 4
    """lights ahead analysed per decision (paper: four)"""
    max_greens: int = 2
    """green phases analysed per light when green now (paper: j <= 2; one fewer when red now)"""
    time_margin_s: float = 1.5
    """shrinks every green window at both ends, s (issue (a))"""
    a_comfort_mps2: float = 2.0
    """comfortable acceleration, m/s^2 (the EV default of `VehicleModel`)"""
    d_comfort_mps2: float = 2.5
    """comfortable deceleration (positive), m/s^2 (the EV default of `VehicleModel`)"""
    friction_safety: float = 0.5
    """usable fraction of μ·g for a planned manoeuvre; half the grip stays in reserve"""
    v_ref_choice: Literal["feasibility", "efficiency"] = "feasibility"
    """"feasibility": admissible speed closest to v (paper "Best Feasibility"); "efficiency":
    the highest admissible speed"""
    min_pass_speed_mps: float = 1.0
    """lowest target speed a plan may use when the road sets a lower minimum, m/s"""
    v_ref_inset_mps: float = 0.3
    """v_ref is taken this far inside v_adm (at most half its width), m/s"""
    dead_band_mps: float = 0.3
    """a warning turns off only this far inside v_adm (at most the inset), m/s"""
    warn_band_mps: float = 1.0
    """a change of speed up to this is not shown while keeping v crosses no red, m/s"""
    entry_factor: float = 0.9
    """a new plan's manoeuvre must fit within this fraction of the acceleration limits"""
    entry_width_mps: float = 0.5
    """a new plan must leave at least this wide an admissible interval, m/s"""
    hysteresis_max_age_s: float = 1.0
    """`previous` older than this is ignored for hysteresis (not for the activation latch), s"""
    stop_gap_m: float = 1.0
    """the stop advice aims to halt this far before the stop line, m"""
    window_cap_s: float = 3600.0
    """open-ended green windows end this long after t, s (J2735: "more than an hour")"""

    def __post_init__(self) -> None:
        positive = (
            "horizon_m",
            "time_margin_s",
            "a_comfort_mps2",
            "d_comfort_mps2",
            "friction_safety",
            "min_pass_speed_mps",
            "stop_gap_m",
            "window_cap_s",
        )
        for name in positive:
            value = getattr(self, name)
            ok = math.isfinite(value) and (value > 0.0 or (name == "time_margin_s" and value == 0))
            if not ok:
                raise ValueError(f"MtlaParams.{name} must be a finite number > 0, got {value}")
        nonnegative = (
            "v_ref_inset_mps",
            "dead_band_mps",
            "warn_band_mps",
            "entry_width_mps",
            "hysteresis_max_age_s",
        )
        for name in nonnegative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"MtlaParams.{name} must be a finite number >= 0, got {value}")
        if self.max_lights < 1 or self.max_greens < 1:
            raise ValueError("MtlaParams.max_lights and max_greens must be >= 1")
        if not (0.0 < self.entry_factor <= 1.0):
            raise ValueError(f"MtlaParams.entry_factor must be in (0, 1], got {self.entry_factor}")
        if self.friction_safety > 1.0:
            raise ValueError(f"MtlaParams.friction_safety must be <= 1, got {self.friction_safety}")
        if self.v_ref_choice not in ("feasibility", "efficiency"):
            raise ValueError(f"MtlaParams.v_ref_choice {self.v_ref_choice!r} is not supported")


DEFAULT_PARAMS = MtlaParams()


@dataclass(frozen=True, slots=True)
class PlannedPass:
    """A light the advice plans to pass on green."""

    signal_id: str
    s_m: float
    """stop-line abscissa, m"""
    green_index: int
    """1 = the next green (current if green now), 2 = the one after (N_pass of the NMPC)"""
    window: tuple[float, float]
    """the green window used [t0, t1], s (same clock as t), margin applied, clipped to now"""
    arrival_s: float
    """planned arrival time at the stop line, s (same clock)"""


@dataclass(frozen=True, slots=True)
class MtlaResult:
    """One MTLA decision for the state (t_s, s_m, v_mps)."""

    active: bool
    warning: WarningColour
    reason: str
    """a `services.contract.Reason` value"""
    v_ref_mps: float | None
    a_ref_mps2: float | None
    v_adm_mps: tuple[float, float] | None
    targets: tuple[PlannedPass, ...]
    n_green: int
    """number of lights the plan passes on green (N_green)"""
    t_s: float
    s_m: float
    v_mps: float

    def reference(self, horizon_s: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """v_ref(t_k), a_ref(t_k) for t_k = t_s + k*dt_s, k = 0..round(horizon_s/dt_s): UAM from
        v_mps at a_ref until v_ref, then CSM (a = 0). With no advice: hold v_mps (a = 0). The stop
        profile decelerates at a_ref to 0 and stays there (m/s, m/s^2)."""
        if not (math.isfinite(horizon_s) and horizon_s >= 0.0):
            raise ValueError(f"horizon_s must be finite and >= 0, got {horizon_s}")
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        tk = np.arange(round(horizon_s / dt_s) + 1, dtype=float) * dt_s
        v0 = self.v_mps
        a = self.a_ref_mps2
        if self.v_ref_mps is None or a is None or a == 0.0:
            return np.full_like(tk, v0), np.zeros_like(tk)
        t_switch = max((self.v_ref_mps - v0) / a, 0.0)  # < 0 cannot happen for MTLA output
        v = v0 + a * np.minimum(tk, t_switch)
        acc = np.where(tk < t_switch, a, 0.0)
        return np.maximum(v, 0.0), acc

    def to_advisory(
        self,
        vehicle_id: str,
        sample_timestamp: float,
        compute_ms: float,
        mode: str = "mtla",
        road_id: str | None = None,
    ) -> Advisory:
        """This result as the contract's `Advisory` (timestamp = t_s, the sample's clock)."""
        return Advisory.model_validate(
            {
                "vehicle_id": vehicle_id,
                "timestamp": self.t_s,
                "sample_timestamp": sample_timestamp,
                "warning": self.warning,
                "reason": self.reason,
                "mode": mode,
                "road_id": road_id,
                "s_m": self.s_m,
                "v_ref_mps": self.v_ref_mps,
                "a_ref_mps2": self.a_ref_mps2,
                "v_adm_mps": self.v_adm_mps,
                "targets": [
                    Target(
                        signal_id=p.signal_id, s_m=p.s_m, green_index=p.green_index, window=p.window
                    )
                    for p in self.targets
                ],
                "n_green": self.n_green,
                "compute_ms": compute_ms,
            }
        )


def _no_advice(active: bool, reason: Reason, t: float, s: float, v: float) -> MtlaResult:
    return MtlaResult(active, "none", reason.value, None, None, None, (), 0, t, s, v)


def advise_mtla(  # noqa: PLR0917 (the agreed interface)
    corridor: Corridor,
    s_m: float,
    v_mps: float,
    t_s: float,
    params: MtlaParams = DEFAULT_PARAMS,
    previous: MtlaResult | None = None,
) -> MtlaResult:
    """One decision (paper flow chart MTL_FC). `previous` is the last result for this vehicle
    (hysteresis, activation latch); None for the first call. s in m, v in m/s, t in s."""
    s, v, t = s_m, v_mps, t_s
    if not (math.isfinite(s) and math.isfinite(t) and math.isfinite(v) and v >= 0.0):
        raise ValueError(f"state must be finite with v >= 0: s={s} m, v={v} m/s, t={t} s")
    lights = corridor.lights
    k0 = bisect_right(corridor.light_s, s)
    if k0 >= len(lights):
        reason = Reason.NO_SIGNAL_DATA if not lights else Reason.INACTIVE
        return _no_advice(False, reason, t, s, v)
    first = lights[k0]
    l1 = first.s_m - s
    # Activation Check (with the latch).
    if l1 > params.horizon_m and not (previous is not None and previous.active):
        return _no_advice(False, Reason.INACTIVE, t, s, v)

    margin = params.time_margin_s
    cap = params.window_cap_s
    max_greens = params.max_greens
    recent = previous is not None and -1e-9 <= t - previous.t_s <= params.hysteresis_max_age_s
    kept: tuple[tuple[str, float, float], ...] = ()
    if recent and previous is not None:
        kept = tuple((p.signal_id, p.window[0], p.window[1]) for p in previous.targets)

    # AMC limits over the UAM stretch [s, s_1]: comfort and friction (lowest μ there).
    a_fric = params.friction_safety * corridor.mu.min_over(s, first.s_m) * G_MPS2
    up_full = min(params.a_comfort_mps2, a_fric)
    dn_full = min(params.d_comfort_mps2, a_fric)
    ef = params.entry_factor
    entry_width = params.entry_width_mps
    v2 = v * v
    low = v2 - 2.0 * dn_full * l1
    r_lo_full = math.sqrt(low) if low > 0.0 else 0.0
    r_hi_full = math.sqrt(v2 + 2.0 * up_full * l1)
    low = v2 - 2.0 * dn_full * ef * l1
    r_lo_entry = math.sqrt(low) if low > 0.0 else 0.0
    r_hi_entry = math.sqrt(v2 + 2.0 * up_full * ef * l1)

    v_min_road = corridor.road.min_speed_mps
    min_pass = params.min_pass_speed_mps
    limits = corridor.limits
    lo_prev, hi_prev = -INF, INF
    s_prev = s
    planned: list[tuple[str, float, int, float, float]] = []  # id, s, j, t0, t1
    first_windows: WindowsAt | None = None
    first_stale = False
    for light in lights[k0 : k0 + params.max_lights]:
        wa = windows_at(light, t, max_greens, margin, cap)
        if first_windows is None:
            first_windows = wa
        if not wa.known:  # issue (e): no plan through a stale/unknown light
            first_stale = not planned
            break
        li = light.s_m - s
        lim_i = limits.min_over(s_prev, light.s_m)
        vmin_i = max(min(v_min_road, lim_i), min_pass)
        passed = False
        for j, w0, w1 in wa.windows:
            t_hi = w1 - t
            if t_hi <= 0.0 or w1 <= w0:
                continue
            # AMC limits for this plan: full if it keeps the previous plan at this light.
            full = False
            for sid, p0, p1 in kept:
                if sid == light.signal_id and (p0 if p0 > w0 else w0) < (p1 if p1 < w1 else w1):
                    full = True
                    break
            r_lo, r_hi = (r_lo_full, r_hi_full) if full else (r_lo_entry, r_hi_entry)
            # Velocity Range Definition (eqs. MUA, MUAC_i1min): arrival time decreases with v_t.
            t_lo = w0 - t
            v_lo = target_speed_for_time(l1, li, v, t_hi)
            v_hi = target_speed_for_time(l1, li, v, t_lo) if t_lo > 0.0 else INF
            # Intersection Check (eq. VminInters), v_adm,0 = [v_min, v_limit].
            floor = vmin_i
            if not planned and floor > r_hi:  # first light: lower v_min to what is reachable
                floor = r_hi
            lo = max(lo_prev, v_lo, floor)
            hi = min(hi_prev, v_hi, lim_i)
            if lo > hi or hi <= 0.0:
                continue
            # Actual Velocity Check; else Acceleration/Deceleration Manoeuvre Check.
            if lo <= v <= hi:
                r_lo, r_hi = r_lo_full, r_hi_full
            lo = max(lo, r_lo)
            need_width = 0.0 if full or (not planned and r_hi < hi) else entry_width
            hi = min(hi, r_hi)
            if hi - lo < need_width or hi <= 0.0:
                continue
            lo_prev, hi_prev = lo, hi
            planned.append((light.signal_id, light.s_m, j, w0, w1))
            passed = True
            break
        if not passed:
            break
        s_prev = light.s_m

    if not planned:
        if first_stale:
            return _no_advice(True, Reason.STALE_SPAT, t, s, v)
        return _stop_or_commit(params=params, wa=first_windows, l1=l1, a_fric=a_fric, t=t, s=s, v=v)
    k_next = k0 + len(planned)
    if k_next < len(lights):  # (f) stay able to stop before the first light not planned
        s_k, s_next = planned[-1][1], lights[k_next].s_m
        a_stop = min(
            params.d_comfort_mps2,
            params.friction_safety * corridor.mu.min_over(s_k, s_next) * G_MPS2,
        )
        cap = math.sqrt(2.0 * a_stop * max(s_next - s_k - params.stop_gap_m, 0.0))
        if lo_prev <= cap < hi_prev:
            hi_prev = cap
    return _advice(
        params=params,
        planned=planned,
        previous=previous if recent else None,
        lo=lo_prev,
        hi=hi_prev,
        l1=l1,
        t=t,
        s=s,
        v=v,
    )


def _stop_or_commit(
    *,
    params: MtlaParams,
    wa: WindowsAt | None,
    l1: float,
    a_fric: float,
    t: float,
    s: float,
    v: float,
) -> MtlaResult:
    """Issue (c): the first light cannot be passed on any green considered."""
    gap = params.stop_gap_m
    if l1 > gap:  # halt at the stop point, gap before the line
        d_stop = v * v / (2.0 * (l1 - gap))
    else:  # at or past the stop point: halt now, before the line
        d_stop = max(v * v / (2.0 * l1), min(params.d_comfort_mps2, a_fric)) if v > 0 else 0.0
    if wa is not None and wa.green_now and v > 0.0 and d_stop > min(params.d_comfort_mps2, a_fric):
        if t + l1 / v < wa.current_green_end:
            return MtlaResult(True, "none", Reason.OK.value, v, 0.0, None, (), 0, t, s, v)
    a_stop = d_stop if d_stop < a_fric else a_fric
    return MtlaResult(
        True, "red", Reason.NO_FEASIBLE.value, 0.0, -a_stop if a_stop else 0.0, None, (), 0, t, s, v
    )


def _advice(
    *,
    params: MtlaParams,
    planned: list[tuple[str, float, int, float, float]],
    previous: MtlaResult | None,
    lo: float,
    hi: float,
    l1: float,
    t: float,
    s: float,
    v: float,
) -> MtlaResult:
    """Step 4: v_ref, a_ref and the warning from the final admissible interval [lo, hi]."""
    half = 0.5 * (hi - lo)
    inset = params.v_ref_inset_mps if params.v_ref_inset_mps < half else half
    band = params.dead_band_mps if params.dead_band_mps < inset else inset
    in_lo, in_hi = lo + inset, hi - inset
    warning: WarningColour
    if lo <= v <= hi:  # AVC passes for every planned light
        warning, v_ref = "none", v
        if (
            previous is not None
            and previous.warning != "none"
            and previous.targets
            and not (lo + band <= v <= hi - band)
        ):
            aim = in_lo if v < in_lo else (in_hi if v > in_hi else v)
            if (aim > v and previous.warning == "green") or (aim < v and previous.warning == "red"):
                warning, v_ref = previous.warning, aim
    else:
        if params.v_ref_choice == "efficiency":
            v_ref = in_hi
        else:
            v_ref = in_lo if v < in_lo else (in_hi if v > in_hi else v)
        warning = "green" if v_ref > v else "red"
        if (
            (previous is None or previous.warning == "none")
            and abs(v_ref - v) <= params.warn_band_mps
            and _keeps_raw_windows(planned, params.time_margin_s, t, s, v)
        ):
            warning = "none"  # a small change, while the margin still protects: not shown
    a_ref = (v_ref * v_ref - v * v) / (2.0 * l1) if v_ref != v else 0.0
    t1 = 2.0 * l1 / (v + v_ref)
    s_first = s + l1
    targets = tuple(
        PlannedPass(
            sid,
            s_i,
            j,
            (w0, w1),
            t + t1 + ((s_i - s_first) / v_ref if s_i > s_first else 0.0),
        )
        for sid, s_i, j, w0, w1 in planned
    )
    return MtlaResult(
        True, warning, Reason.OK.value, v_ref, a_ref, (lo, hi), targets, len(targets), t, s, v
    )


def _keeps_raw_windows(
    planned: list[tuple[str, float, int, float, float]], margin: float, t: float, s: float, v: float
) -> bool:
    """True when, at constant speed v, every planned light is reached inside its green window
    before the margin was applied (keeping v then crosses no red)."""
    if v <= 0.0:
        return False
    for _sid, s_i, _j, w0, w1 in planned:
        arrival = t + (s_i - s) / v
        if not (w0 - margin <= arrival <= w1 + margin):
            return False
    return True
