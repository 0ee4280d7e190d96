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

from services.geometry.road import RoadGeometry, enu_from_geodetic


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


def match_on_road(road: RoadGeometry, lat: float, lon: float) -> tuple[float, float, float]:
    """Abscissa s (m, unclamped beyond the ends), signed lateral offset (m, + left) and the
    road heading (deg) of the closest point of `road` to (lat, lon)."""
    pe, pn = enu_from_geodetic(lat, lon, road.origin)
    e0, n0 = road.east[:-1], road.north[:-1]
    de, dn = np.diff(road.east), np.diff(road.north)
    seg2 = de * de + dn * dn
    f = ((pe - e0) * de + (pn - n0) * dn) / seg2
    fc = np.clip(f, 0.0, 1.0)
    dist2 = (e0 + fc * de - pe) ** 2 + (n0 + fc * dn - pn) ** 2
    k = int(np.argmin(dist2))
    seg_len = math.sqrt(float(seg2[k]))
    # Beyond the ends, extrapolate along the first/last segment so overshoot is measurable.
    fk = float(f[k]) if (k == 0 and f[k] < 0) or (k == len(de) - 1 and f[k] > 1) else float(fc[k])
    s = float(road.s_at_vertex[k]) + fk * seg_len * road.scale
    cross = (float(de[k]) * (pn - float(n0[k])) - float(dn[k]) * (pe - float(e0[k]))) / seg_len
    heading = math.degrees(math.atan2(float(de[k]), float(dn[k]))) % 360.0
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
