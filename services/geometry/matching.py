"""Map matching: a GPS fix (lat, lon, heading) to (road, abscissa s, lateral offset, heading
error) — the paper's "Localization" block.

The fix is projected onto every segment of every road in the road's ENU frame; the closest
projection wins. A fix is off-road (None) when it is farther than `max_lateral_m` from every
road, projects more than `max_overshoot_m` before the start or past the end, or — when the
vehicle moves (speed unknown or >= `min_speed_for_heading_mps`) — heads more than
`max_heading_error_deg` away from the road direction (driving the wrong way).
Lateral offset is positive to the left of the direction of travel.
"""

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from services.geometry.road import RoadGeometry


@dataclass(frozen=True)
class MatchLimits:
    """When a fix still counts as on a road."""

    max_lateral_m: float = 15.0
    max_heading_error_deg: float = 60.0
    max_overshoot_m: float = 20.0
    min_speed_for_heading_mps: float = 1.0


@dataclass(frozen=True)
class MapMatch:
    """Where a fix lies on a road."""

    road_id: str
    s_m: float
    lateral_m: float
    heading_error_deg: float


def _wrap_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


SCALAR_SEGMENTS_MAX = 16
"""Polylines with at most this many segments are searched in plain floats (faster than numpy
for a few segments, same arithmetic); longer ones with numpy."""


def match_on_road(road: RoadGeometry, lat: float, lon: float) -> tuple[float, float, float]:
    """Abscissa s (m, unclamped beyond the ends), signed lateral offset (m, + left) and the
    road heading (deg) of the closest point of `road` to (lat, lon)."""
    pe, pn = road.frame.enu(lat, lon)
    segments = road.segments
    n = len(segments)
    if n <= SCALAR_SEGMENTS_MAX:
        k, best, f_k, fc_k = 0, math.inf, 0.0, 0.0
        for j, (e0, n0, de, dn, seg2) in enumerate(segments):
            f = ((pe - e0) * de + (pn - n0) * dn) / seg2
            fc = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
            dx, dy = e0 + fc * de - pe, n0 + fc * dn - pn
            dist2 = dx * dx + dy * dy
            if dist2 < best:
                k, best, f_k, fc_k = j, dist2, f, fc
        e0_k, n0_k, de_k, dn_k, seg2_k = segments[k]
    else:
        e_a, n_a = road.east[:-1], road.north[:-1]
        de_a, dn_a = np.diff(road.east), np.diff(road.north)
        f_all = ((pe - e_a) * de_a + (pn - n_a) * dn_a) / (de_a * de_a + dn_a * dn_a)
        fc_all = np.clip(f_all, 0.0, 1.0)
        dist2_all = (e_a + fc_all * de_a - pe) ** 2 + (n_a + fc_all * dn_a - pn) ** 2
        k = int(np.argmin(dist2_all))
        f_k, fc_k = float(f_all[k]), float(fc_all[k])
        e0_k, n0_k, de_k, dn_k, seg2_k = segments[k]
    seg_len = math.sqrt(seg2_k)
    # Beyond the ends, extrapolate along the first/last segment so overshoot is measurable.
    fk = f_k if (k == 0 and f_k < 0) or (k == n - 1 and f_k > 1) else fc_k
    s = float(road.s_at_vertex[k]) + fk * seg_len * road.scale
    cross = (de_k * (pn - n0_k) - dn_k * (pe - e0_k)) / seg_len
    heading = math.degrees(math.atan2(de_k, dn_k)) % 360.0
    return s, cross, heading


class MapMatcher:
    """Matches fixes against a set of roads."""

    def __init__(self, roads: Iterable[RoadGeometry], limits: MatchLimits | None = None) -> None:
        self.roads = {r.road_id: r for r in roads}
        self.limits = limits or MatchLimits()

    def match(
        self,
        lat: float,
        lon: float,
        heading_deg: float | None = None,
        speed_mps: float | None = None,
    ) -> MapMatch | None:
        """The best match of the fix, or None if it is off every road."""
        lim = self.limits
        best: MapMatch | None = None
        use_heading = heading_deg is not None and (
            speed_mps is None or speed_mps >= lim.min_speed_for_heading_mps
        )
        for road in self.roads.values():
            s, lateral, road_heading = match_on_road(road, lat, lon)
            if abs(lateral) > lim.max_lateral_m:
                continue
            if s < -lim.max_overshoot_m or s > road.length_m + lim.max_overshoot_m:
                continue
            err = _wrap_deg((heading_deg or 0.0) - road_heading) if heading_deg is not None else 0.0
            if use_heading and abs(err) > lim.max_heading_error_deg:
                continue
            candidate = MapMatch(road.road_id, min(max(s, 0.0), road.length_m), lateral, err)
            if best is None or abs(candidate.lateral_m) < abs(best.lateral_m):
                best = candidate
        return best
