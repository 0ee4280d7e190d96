"""Closed-form motion profiles of the non-optimal MTLA (paper section "Non-optimal MTLA").

The vehicle is a point mass at its front (paper, hyp. 1) with speed v (m/s) now. The light being
analysed is at distance l_i (m) ahead; the first light ahead at l_1 <= l_i. Two profiles:

- UAM, to the first light (eq. MUA): uniform acceleration a over d = l_1,
  ``d = v t + a t^2 / 2``, ``v_target = v + a t``;
- UAM + CSM, to the i-th light (eq. MUAC_eq): the same UAM over l_1, then constant speed v_t
  over d_2 = l_i - l_1: ``d_1 = v t_1 + a t_1^2 / 2``, ``v_t = v + a t_1``, ``d_2 = v_t t_2``,
  ``t_tot = t_1 + t_2``.

Each system has one unknown too many; it is closed by fixing either the arrival time at the light
(``*_for_time``) or the target speed (``*_for_speed``). Times are seconds from now.

Degenerate cases (the paper is silent; chosen here and tested):
- ``l_i = l_1`` (the first light, or two stop lines at one abscissa): UAM+CSM is the UAM;
- an arrival time so late that the UAM would have to reverse (``2 l_1 / t < v``): the latest
  UAM arrival is a stop exactly at the line at ``2 l_1 / v``; the result has ``v_target = 0``,
  ``stops = True`` and that earlier arrival time (the vehicle would then wait at the line);
- ``v = 0``: every formula holds (eq. MUAC_i1min gives ``v_t = (l_1 + l_i) / t``);
- ``v = v_target = 0``: the light is never reached, arrival time ``inf``;
- an infinite arrival time (a green without known end): target speed 0.
Arguments that describe no motion (l_1 <= 0, l_i < l_1, v < 0, t <= 0, NaN) raise ValueError.
"""

import math
from dataclasses import dataclass

INF = math.inf


@dataclass(frozen=True, slots=True)
class Manoeuvre:
    """A UAM (+ CSM) profile: the target speed reached at the first stop line and its timing."""

    v_target_mps: float
    """speed at the end of the UAM (at the first stop line), m/s"""
    a_mps2: float
    """uniform acceleration of the UAM, m/s^2 (negative: deceleration)"""
    t_accel_s: float
    """duration of the UAM (time to the first stop line), s"""
    t_total_s: float
    """arrival time at the light analysed, s from now (= t_accel_s for the first light)"""
    stops: bool = False
    """True when the UAM ends at standstill at the first stop line (see the module docstring)"""


def _check(l1: float, li: float, v: float) -> None:
    if not (math.isfinite(l1) and l1 > 0.0):
        raise ValueError(f"l1 must be a finite distance > 0 m, got {l1}")
    if not (math.isfinite(li) and li >= l1):
        raise ValueError(f"li must be finite and >= l1 = {l1} m, got {li}")
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"v must be a finite speed >= 0 m/s, got {v}")


def _check_time(t: float) -> None:
    if math.isnan(t) or t <= 0.0:
        raise ValueError(f"arrival time must be > 0 s, got {t}")


def _check_speed(v_target: float) -> None:
    if not (math.isfinite(v_target) and v_target >= 0.0):
        raise ValueError(f"v_target must be a finite speed >= 0 m/s, got {v_target}")


def uam_for_time(l1: float, v: float, t: float) -> Manoeuvre:
    """Eq. MUA with the arrival time fixed: reach the first light (l1, m) at t (s) from v (m/s).

    ``a = 2 (l1 - v t) / t^2``, ``v_target = v + a t = 2 l1 / t - v``. When ``2 l1 / t < v`` the
    vehicle would have to stop first: returns the stop at the line (``stops=True``).
    """
    _check(l1, l1, v)
    _check_time(t)
    v_target = 2.0 * l1 / t - v if math.isfinite(t) else -v
    if v_target < 0.0 or (v_target == 0.0 and v > 0.0):
        t_stop = 2.0 * l1 / v
        return Manoeuvre(0.0, -v * v / (2.0 * l1), t_stop, t_stop, stops=True)
    if v_target == 0.0:  # v == 0 and t == inf: standing still
        return Manoeuvre(0.0, 0.0, INF, INF, stops=True)
    a = 2.0 * (l1 - v * t) / (t * t)
    return Manoeuvre(v_target, a, t, t)


def uam_for_speed(l1: float, v: float, v_target: float) -> Manoeuvre:
    """Eq. MUA with the target speed fixed: ``t = 2 l1 / (v + v_target)``,
    ``a = (v_target^2 - v^2) / (2 l1)`` (m, m/s -> s, m/s^2)."""
    _check(l1, l1, v)
    _check_speed(v_target)
    a = (v_target * v_target - v * v) / (2.0 * l1)
    total = v + v_target
    t = 2.0 * l1 / total if total > 0.0 else INF
    return Manoeuvre(v_target, a, t, t, stops=v_target == 0.0)


def target_speed_for_time(l1: float, li: float, v: float, t: float) -> float:
    """The target speed v_t (m/s) of the UAM(+CSM) profile arriving at the light at li (m) at t (s).

    First light (li == l1): ``max(0, 2 l1 / t - v)`` (eq. MUA). i-th light: the positive root of
    ``t v_t^2 + (t v - l1 - li) v_t - (li - l1) v = 0`` (eq. MUAC_i1min), evaluated in the
    cancellation-free form when ``t v > l1 + li``. Unchecked (hot loop): l1 > 0, li >= l1,
    v >= 0, t > 0 (inf allowed, giving 0).
    """
    if t == INF:
        return 0.0
    d2 = li - l1
    if d2 <= 0.0:
        vt = 2.0 * l1 / t - v
        return vt if vt > 0.0 else 0.0
    b = t * v - l1 - li
    root = math.sqrt(b * b + 4.0 * t * v * d2)
    if b <= 0.0:
        return (root - b) / (2.0 * t)
    return 2.0 * d2 * v / (b + root)


def uam_csm_for_time(l1: float, li: float, v: float, t_tot: float) -> Manoeuvre:
    """Eq. MUAC_eq with the total time fixed, solved in closed form (eq. MUAC_i1min).

    ``v_t = (li + l1 - t v + sqrt((-li - l1 + t v)^2 + 4 t v (li - l1))) / (2 t)``,
    ``t_1 = t - (li - l1) / v_t``, ``a = 2 l1 / t_1^2 - 2 v / t_1`` (m, m/s, s -> m/s, s, m/s^2).
    With ``li == l1`` this is `uam_for_time`.
    """
    _check(l1, li, v)
    _check_time(t_tot)
    if li == l1:
        return uam_for_time(l1, v, t_tot)
    if not math.isfinite(t_tot):
        return Manoeuvre(0.0, -v * v / (2.0 * l1), 2.0 * l1 / v if v > 0 else INF, INF, True)
    v_t = target_speed_for_time(l1, li, v, t_tot)
    t1 = 2.0 * l1 / (v + v_t)  # = t_tot - (li - l1) / v_t, without the cancellation
    a = 2.0 * l1 / (t1 * t1) - 2.0 * v / t1
    return Manoeuvre(v_t, a, t1, t_tot)


def uam_csm_for_speed(l1: float, li: float, v: float, v_target: float) -> Manoeuvre:
    """Eq. MUAC_eq with the target speed fixed: ``t_1 = 2 l1 / (v + v_t)``,
    ``t_2 = (li - l1) / v_t``, ``a = (v_t^2 - v^2) / (2 l1)``, ``t_tot = t_1 + t_2``."""
    _check(l1, li, v)
    _check_speed(v_target)
    first = uam_for_speed(l1, v, v_target)
    d2 = li - l1
    if d2 == 0.0:
        return first
    t2 = d2 / v_target if v_target > 0.0 else INF
    return Manoeuvre(v_target, first.a_mps2, first.t_accel_s, first.t_accel_s + t2, first.stops)


def arrival_time(l1: float, li: float, v: float, v_target: float) -> float:
    """Arrival time (s from now) at li (m) of the UAM(+CSM) profile with target speed v_target.

    Unchecked (hot loop) form of ``uam_csm_for_speed(...).t_total_s``: l1 > 0, li >= l1.
    """
    total = v + v_target
    if total <= 0.0:
        return INF
    t1 = 2.0 * l1 / total
    d2 = li - l1
    if d2 <= 0.0:
        return t1
    return t1 + d2 / v_target if v_target > 0.0 else INF


def stopping_deceleration(d: float, v: float) -> float:
    """Deceleration (m/s^2, >= 0) that stops from v (m/s) in d (m): ``v^2 / (2 d)``."""
    if not (math.isfinite(d) and d > 0.0):
        raise ValueError(f"stopping distance must be finite and > 0 m, got {d}")
    _check_speed(v)
    return v * v / (2.0 * d)


def reachable_speeds(l1: float, v: float, a_up: float, a_down: float) -> tuple[float, float]:
    """Speeds (m/s) a UAM over l1 (m) from v (m/s) can end at with acceleration <= a_up and
    deceleration <= a_down (both m/s^2, >= 0): ``[sqrt(max(0, v^2 - 2 a_down l1)),
    sqrt(v^2 + 2 a_up l1)]`` — the feasible set of the Acceleration/Deceleration Manoeuvre Check."""
    v2 = v * v
    low = v2 - 2.0 * a_down * l1
    return (math.sqrt(low) if low > 0.0 else 0.0, math.sqrt(v2 + 2.0 * a_up * l1))
