"""A road as a path with abscissa s, in a local East-North-Up frame (pymap3d, WGS84).

The frame's origin is the road's `origin`; heights are 0. A straight scenario road is the
segment from the origin along `heading_deg` for `length_m`; a polyline road is its vertices.

Choice (SCENARIOS.md is silent): when a polyline's geometric length differs from `length_m`,
abscissas are scaled so that the polyline's end is at `length_m` (s = s_geom · length_m / L_geom).
"""

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from services.contract.models import LatLon, Road, SignalRef, SpeedLimitSegment
from services.contract.scenario import KMH, Scenario


def enu_from_geodetic(lat: float, lon: float, origin: LatLon) -> tuple[float, float]:
    """East and north of (lat, lon) from `origin`, m."""
    e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, origin.lat, origin.lon, 0.0)
    return float(e), float(n)


def geodetic_from_enu(east: float, north: float, origin: LatLon) -> tuple[float, float]:
    """Latitude and longitude, deg, of the point `east`, `north` metres from `origin`.

    The exact inverse of `enu_from_geodetic`: the point on the ellipsoid (height 0) whose
    east and north are the given ones. Taking up = 0 instead would give a point above the
    ellipsoid (the tangent plane rises by d²/2R), whose height-0 projection is off by about
    d³/2R² (1.5 mm at 5 km, 12 mm at 10 km). The up value is found by a fixed-point
    iteration, up -= height; each step shrinks the height by a factor (d/R)², so three
    steps reach round-off for any d below a few hundred km.
    """
    up = 0.0
    lat, lon, height = pymap3d.enu2geodetic(east, north, up, origin.lat, origin.lon, 0.0)
    for _ in range(3):
        up -= float(height)
        lat, lon, height = pymap3d.enu2geodetic(east, north, up, origin.lat, origin.lon, 0.0)
    return float(lat), float(lon)


@dataclass(frozen=True)
class RoadGeometry:
    """A road's path in ENU: vertices, cumulative abscissa and segment directions."""

    road_id: str
    origin: LatLon
    length_m: float
    east: np.ndarray
    north: np.ndarray
    s_at_vertex: np.ndarray
    scale: float

    @classmethod
    def from_road(cls, road: Road) -> "RoadGeometry":
        """Build the path of a contract `Road` (its polyline, in its origin's frame)."""
        pts = [enu_from_geodetic(lat, lon, road.origin) for lat, lon in road.polyline]
        east = np.array([p[0] for p in pts])
        north = np.array([p[1] for p in pts])
        seg = np.hypot(np.diff(east), np.diff(north))
        if np.any(seg <= 0.0):
            raise ValueError(f"road {road.road_id}: polyline has repeated vertices")
        geom_len = float(seg.sum())
        scale = road.length_m / geom_len
        s_at_vertex = np.concatenate([[0.0], np.cumsum(seg)]) * scale
        return cls(road.road_id, road.origin, road.length_m, east, north, s_at_vertex, scale)

    def enu_at(self, s_m: float) -> tuple[float, float, float]:
        """East, north (m) and heading (deg clockwise from north) at abscissa `s_m` (clamped)."""
        s = min(max(s_m, 0.0), self.length_m)
        k = int(np.searchsorted(self.s_at_vertex, s, side="right") - 1)
        k = min(max(k, 0), len(self.east) - 2)
        seg_len = self.s_at_vertex[k + 1] - self.s_at_vertex[k]
        f = (s - self.s_at_vertex[k]) / seg_len
        de = self.east[k + 1] - self.east[k]
        dn = self.north[k + 1] - self.north[k]
        heading = math.degrees(math.atan2(de, dn)) % 360.0
        return float(self.east[k] + f * de), float(self.north[k] + f * dn), heading

    def position_at(self, s_m: float) -> tuple[float, float, float]:
        """Latitude, longitude (deg) and heading (deg clockwise from north) at abscissa `s_m`."""
        east, north, heading = self.enu_at(s_m)
        lat, lon = geodetic_from_enu(east, north, self.origin)
        return lat, lon, heading


def road_from_scenario(scenario: Scenario) -> Road:
    """The contract `Road` of a scenario: its polyline (computed for a straight road), the
    static speed limit over the whole length, the minimum speed and the stop lines."""
    spec = scenario.road
    if spec.polyline is not None:
        polyline = [(lat, lon) for lat, lon in spec.polyline]
    else:
        h = math.radians(spec.heading_deg)
        end = geodetic_from_enu(
            spec.length_m * math.sin(h), spec.length_m * math.cos(h), scenario.origin
        )
        polyline = [(scenario.origin.lat, scenario.origin.lon), end]
    return Road(
        road_id=spec.id,
        length_m=spec.length_m,
        origin=scenario.origin,
        polyline=polyline,
        speed_limit=[
            SpeedLimitSegment(from_m=0.0, to_m=spec.length_m, limit_mps=spec.speed_limit_kmh * KMH)
        ],
        min_speed_mps=spec.min_speed_kmh * KMH,
        signals=[SignalRef(signal_id=s.id, s_m=s.s_m) for s in scenario.signals_by_s()],
    )
