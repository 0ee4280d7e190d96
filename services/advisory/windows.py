"""Green windows of a signal from its `SignalState` (input of the "Green Check"/"Red Check").

A `SignalState` lists the current phase first, then predicted ones. `compile_timing` turns it
once into plain floats; `windows_at` then answers, for a decision at time t, whether the light
is usable, whether it is green now, and which green windows j = 1, 2, ... to analyse.

Choices (the paper assumes exact, deterministic phases; documented here and tested):
- only `green` is green; yellow and red are red (paper, hyp. 3); `dark` and `unknown` are not
  green either, and a light whose current phase is dark/unknown, that is `stale`, that has no
  events, or whose events all ended before t, is *unknown*: no plan goes through it;
- greens after a future dark/unknown phase are not used (nothing is known past it);
- with uncertain timing (actuated lights), a green window is the part that is certainly green:
  it starts at the latest possible end of the phase before (`max_end`, else `likely_end`, else
  `min_end`) and ends at the green's earliest end (`min_end`, else `likely_end`, else `max_end`);
  a green without any end is open-ended (``inf``); events after an open-ended phase are ignored;
- consecutive green events are one window;
- j counts the green windows from the current one (green now) or the next one (red now):
  green now -> up to `max_greens` windows, red now -> up to ``max(1, max_greens - 1)`` (paper:
  "if the phase is red, only the first green is analysed", with max_greens = 2);
- each window is shrunk by the time margin at both ends (issue (a)), then clipped to
  ``[t, t + cap]`` so that reported windows are finite; a window that is empty after shrinking
  keeps its index j and is simply infeasible.
"""

import math
from dataclasses import dataclass

from services.contract import SignalState

INF = math.inf


@dataclass(frozen=True, slots=True)
class LightTiming:
    """One signal as plain floats: stop line, green windows and what is unknown (all s)."""

    signal_id: str
    s_m: float
    usable: bool
    """False when the state is stale or has no events"""
    greens: tuple[tuple[float, float], ...]
    """certainly-green windows [t0, t1), in time order (t0 may be -inf, t1 may be inf)"""
    unknown: tuple[tuple[float, float], ...]
    """spans of dark/unknown phases"""
    known_until: float
    """end of the last listed phase (inf if open-ended)"""


def _early_end(ev_min: float | None, ev_likely: float | None, ev_max: float | None) -> float:
    for x in (ev_min, ev_likely, ev_max):
        if x is not None:
            return x
    return INF


def _late_end(ev_min: float | None, ev_likely: float | None, ev_max: float | None) -> float:
    for x in (ev_max, ev_likely, ev_min):
        if x is not None:
            return x
    return INF


def compile_timing(state: SignalState) -> LightTiming:
    """Convert a `SignalState` into a `LightTiming` (done once per map update, not per call)."""
    usable = not state.stale and len(state.events) > 0
    greens: list[tuple[float, float]] = []
    unknown: list[tuple[float, float]] = []
    prev_late = -INF
    known_until = -INF
    if usable:
        for ev in state.events:
            start = ev.start if ev.start is not None else prev_late
            early = _early_end(ev.min_end, ev.likely_end, ev.max_end)
            late = _late_end(ev.min_end, ev.likely_end, ev.max_end)
            if ev.state == "green":
                t0, t1 = max(start, prev_late), early
                if greens and abs(greens[-1][1] - t0) <= 1e-6:
                    greens[-1] = (greens[-1][0], t1)
                elif t1 > t0:
                    greens.append((t0, t1))
            elif ev.state in ("dark", "unknown"):
                unknown.append((start, late))
            prev_late = late
            known_until = late
            if late == INF:
                break
    return LightTiming(
        signal_id=state.signal_id,
        s_m=state.s_m,
        usable=usable,
        greens=tuple(greens),
        unknown=tuple(unknown),
        known_until=known_until,
    )


@dataclass(frozen=True, slots=True)
class WindowsAt:
    """What a light offers at decision time t."""

    known: bool
    """False: stale/unknown SPaT, no plan through this light"""
    green_now: bool
    current_green_end: float
    """raw (unshrunk) end of the current green, s; nan when red now"""
    windows: tuple[tuple[int, float, float], ...]
    """(j, t0, t1): the shrunk, clipped window of green j, s (may be empty: t1 <= t0)"""


UNKNOWN = WindowsAt(False, False, math.nan, ())


def windows_at(
    timing: LightTiming, t: float, max_greens: int, margin_s: float, cap_s: float
) -> WindowsAt:
    """The green windows j = 1.. of `timing` to analyse at time t (s), shrunk by `margin_s` at
    both ends and clipped to ``[t, t + cap_s]`` (see the module docstring)."""
    if not timing.usable or t >= timing.known_until:
        return UNKNOWN
    cutoff = INF
    for a, b in timing.unknown:
        if a <= t < b:
            return UNKNOWN
        if t < a < cutoff:
            cutoff = a
    greens = timing.greens
    n = len(greens)
    k = 0
    while k < n and greens[k][1] <= t:
        k += 1
    if k == n:
        return WindowsAt(True, False, math.nan, ())
    green_now = greens[k][0] <= t
    count = max_greens if green_now else max(1, max_greens - 1)
    horizon = t + cap_s
    out: list[tuple[int, float, float]] = []
    for j in range(count):
        if k + j >= n:
            break
        a, b = greens[k + j]
        if a >= cutoff:
            break
        lo = a + margin_s
        hi = b - margin_s
        out.append((j + 1, lo if lo > t else t, hi if hi < horizon else horizon))
    return WindowsAt(True, green_now, greens[k][1] if green_now else math.nan, tuple(out))
