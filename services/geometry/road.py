"""A road as a path with abscissa s, in a local East-North-Up frame (pymap3d, WGS84).

The frame's origin is the road's `origin`; heights are 0. A straight scenario road is the
segment from the origin along `heading_deg` for `length_m`; a polyline road is its vertices.

Choice (SCENARIOS.md is silent): when a polyline's geometric length differs from `length_m`,
abscissas are scaled so that the polyline's end is at `length_m` (s = s_geom · length_m / L_geom).
"""

import math
from dataclasses import dataclass, field

import numpy as np
import pymap3d

from services.contract.models import LatLon, Road, SignalRef, SpeedLimitSegment
from services.contract.scenario import KMH, Scenario


def enu_from_geodetic(lat: float, lon: float, origin: LatLon) -> tuple[float, float]:
    """East and north of (lat, lon) from `origin`, m."""
    e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, origin.lat, origin.lon, 0.0)
    return float(e), float(n)


_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
_A2 = _WGS84.semimajor_axis**2
_B_OVER_A_2 = (_WGS84.semiminor_axis / _WGS84.semimajor_axis) ** 2


@dataclass(frozen=True)
class EnuFrame:
    """The ENU frame at `origin` (height 0), set up once for fast conversions of fixes.

    `enu` is `enu_from_geodetic` with the origin's ECEF position and rotation precomputed and
    scalar `math` instead of pymap3d's numpy calls: the same formulas in the same order
    (geodetic -> ECEF on WGS84, difference, rotation), so the results agree to rounding
    (well below a micrometre); about ten times faster per fix.
    """

    origin: LatLon
    _x0: float = field(init=False, repr=False)
    _y0: float = field(init=False, repr=False)
    _z0: float = field(init=False, repr=False)
    _sin_lat0: float = field(init=False, repr=False)
    _cos_lat0: float = field(init=False, repr=False)
    _sin_lon0: float = field(init=False, repr=False)
    _cos_lon0: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lat0, lon0 = math.radians(self.origin.lat), math.radians(self.origin.lon)
        x0, y0, z0 = _ecef(lat0, lon0)
        for name, value in (
            ("_x0", x0),
            ("_y0", y0),
            ("_z0", z0),
            ("_sin_lat0", math.sin(lat0)),
            ("_cos_lat0", math.cos(lat0)),
            ("_sin_lon0", math.sin(lon0)),
            ("_cos_lon0", math.cos(lon0)),
        ):
            object.__setattr__(self, name, value)

    def enu(self, lat: float, lon: float) -> tuple[float, float]:
        """East and north of (lat, lon) (deg, height 0) from the origin, m."""
        x, y, z = _ecef(math.radians(lat), math.radians(lon))
        u, v, w = x - self._x0, y - self._y0, z - self._z0
        t = self._cos_lon0 * u + self._sin_lon0 * v
        east = -self._sin_lon0 * u + self._cos_lon0 * v
        north = -self._sin_lat0 * t + self._cos_lat0 * w
        return east, north


def _ecef(lat: float, lon: float) -> tuple[float, float, float]:
    """ECEF of a point at height 0 (radians in), m: pymap3d.geodetic2ecef's formulas."""
    cos_lat, sin_lat = math.cos(lat), math.sin(lat)
    n = _A2 / math.hypot(_WGS84.semimajor_axis * cos_lat, _WGS84.semiminor_axis * sin_lat)
    return n * cos_lat * math.cos(lon), n * cos_lat * math.sin(lon), n * _B_OVER_A_2 * sin_lat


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
    frame: EnuFrame = field(init=False, repr=False, compare=False)
    """the ENU frame at `origin`, for fast map matching"""
    segments: tuple[tuple[float, float, float, float, float], ...] = field(
        init=False, repr=False, compare=False
    )
    """per segment (east0, north0, d_east, d_north, length^2) as floats, m and m^2"""

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", EnuFrame(self.origin))
        de, dn = np.diff(self.east), np.diff(self.north)
        segments = tuple(
            (float(e0), float(n0), float(a), float(b), float(a * a + b * b))
            for e0, n0, a, b in zip(self.east[:-1], self.north[:-1], de, dn, strict=True)
        )
        object.__setattr__(self, "segments", segments)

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
