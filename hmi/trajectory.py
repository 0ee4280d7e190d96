"""A vehicle's (t, s) history and its advised path ahead, for the time–space diagram.

`Trajectory` keeps a bounded history of (site time s, abscissa m). Choices: points closer
than `min_dt_s` to the previous one are skipped (the diagram needs no more); a point older than
the last is dropped (out of order), unless it is more than `restart_back_s` older, which means
the site clock restarted (a new simulation run) and the history starts again.

`advised_path` turns an `Advisory` into the (t, s) path the advice plans: its NMPC `profile`
integrated with the trapezoidal rule when present, else a constant `v_ref` extrapolation.
"""

from collections import deque
from typing import Literal

from services.contract import Advisory

PathKind = Literal["profile", "v-ref", "none"]


class Trajectory:
    """Bounded (t, s) history of one vehicle."""

    def __init__(
        self, max_points: int = 3000, min_dt_s: float = 0.2, restart_back_s: float = 5.0
    ) -> None:
        self.min_dt_s = min_dt_s
        self.restart_back_s = restart_back_s
        self._points: deque[tuple[float, float]] = deque(maxlen=max_points)

    def __len__(self) -> int:
        return len(self._points)

    def add(self, t: float, s: float) -> bool:
        """Record abscissa `s` (m) at site time `t` (s); return whether it was kept."""
        if self._points:
            last_t = self._points[-1][0]
            if t < last_t - self.restart_back_s:
                self._points.clear()
            elif t < last_t + self.min_dt_s:
                return False
        self._points.append((t, s))
        return True

    def trim(self, t_from: float) -> None:
        """Forget points before site time `t_from` (s)."""
        while self._points and self._points[0][0] < t_from:
            self._points.popleft()

    def points(
        self, t_from: float | None = None, max_points: int = 400
    ) -> list[tuple[float, float]]:
        """Points at or after `t_from`, thinned evenly to at most `max_points`; the latest is
        always included."""
        pts = [p for p in self._points if t_from is None or p[0] >= t_from]
        if len(pts) <= max_points:
            return pts
        step = -(-len(pts) // max_points)
        thinned = pts[::step]
        if thinned[-1] != pts[-1]:
            thinned[-1] = pts[-1]
        return thinned


def advised_path(
    advisory: Advisory, horizon_s: float, road_length_m: float | None = None
) -> tuple[PathKind, list[tuple[float, float]]]:
    """The (t, s) path ahead that `advisory` plans, from (sample time, `s_m`), s and m.

    With a `profile` (NMPC horizon, one speed per `dt_s`): s integrated by the trapezoidal rule
    over at most `horizon_s`. Without: a straight line at `v_ref_mps` for `horizon_s`. Both stop
    at `road_length_m` when given. ("none", []) when the advisory has no `s_m` or no speed.
    """
    if advisory.s_m is None:
        return "none", []
    t0, s0 = advisory.sample_timestamp, advisory.s_m
    end_s = road_length_m if road_length_m is not None else float("inf")
    prof = advisory.profile
    if prof is not None and prof.v_mps:
        path = [(t0, s0)]
        t, s = t0, s0
        v = [max(0.0, x) for x in prof.v_mps]
        for k in range(1, len(v)):
            if t + prof.dt_s > t0 + horizon_s + 1e-9 or s >= end_s:
                break
            ds = 0.5 * (v[k - 1] + v[k]) * prof.dt_s
            if s + ds > end_s:
                frac = (end_s - s) / ds
                path.append((t + frac * prof.dt_s, end_s))
                break
            t, s = t + prof.dt_s, s + ds
            path.append((t, s))
        return "profile", path
    v_ref = advisory.v_ref_mps
    if v_ref is None:
        return "none", []
    h = horizon_s
    if v_ref > 0.0 and s0 + v_ref * h > end_s:
        h = max(0.0, (end_s - s0) / v_ref)
    return "v-ref", [(t0, s0), (t0 + h, s0 + v_ref * h)]
