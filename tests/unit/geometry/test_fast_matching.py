"""The fast paths of map matching give what the pymap3d/numpy formulation gives, to rounding:
`EnuFrame.enu` against `enu_from_geodetic`, and `match_on_road` (plain floats for a few
segments, numpy for many) against the reference written here with pymap3d and numpy."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.contract import LatLon, Road, SpeedLimitSegment
from services.geometry import RoadGeometry
from services.geometry.matching import SCALAR_SEGMENTS_MAX, match_on_road
from services.geometry.road import EnuFrame, enu_from_geodetic, geodetic_from_enu

ORIGIN = LatLon(lat=45.503, lon=9.156)
UM = 1e-6


def reference_match(road: RoadGeometry, lat: float, lon: float) -> tuple[float, float, float]:
    """match_on_road as first written: pymap3d for ENU, numpy over every segment."""
    pe, pn = enu_from_geodetic(lat, lon, road.origin)
    e0, n0 = road.east[:-1], road.north[:-1]
    de, dn = np.diff(road.east), np.diff(road.north)
    seg2 = de * de + dn * dn
    f = ((pe - e0) * de + (pn - n0) * dn) / seg2
    fc = np.clip(f, 0.0, 1.0)
    dist2 = (e0 + fc * de - pe) ** 2 + (n0 + fc * dn - pn) ** 2
    k = int(np.argmin(dist2))
    seg_len = math.sqrt(float(seg2[k]))
    fk = float(f[k]) if (k == 0 and f[k] < 0) or (k == len(de) - 1 and f[k] > 1) else float(fc[k])
    s = float(road.s_at_vertex[k]) + fk * seg_len * road.scale
    cross = (float(de[k]) * (pn - float(n0[k])) - float(dn[k]) * (pe - float(e0[k]))) / seg_len
    heading = math.degrees(math.atan2(float(de[k]), float(dn[k]))) % 360.0
    return s, cross, heading


def zigzag(n_segments: int) -> RoadGeometry:
    """A polyline of `n_segments` segments of 40 m, turning 25 degrees left and right."""
    pts = [(0.0, 0.0)]
    for k in range(n_segments):
        h = math.radians(60.0 + (25.0 if k % 2 else -25.0))
        e, n = pts[-1]
        pts.append((e + 40.0 * math.sin(h), n + 40.0 * math.cos(h)))
    polyline = [geodetic_from_enu(e, n, ORIGIN) for e, n in pts]
    length = 40.0 * n_segments
    road = Road(
        road_id=f"zigzag{n_segments}",
        length_m=length,
        origin=ORIGIN,
        polyline=polyline,
        speed_limit=[SpeedLimitSegment(from_m=0.0, to_m=length, limit_mps=13.9)],
        min_speed_mps=5.0,
    )
    return RoadGeometry.from_road(road)


SHORT, LONG = zigzag(3), zigzag(SCALAR_SEGMENTS_MAX + 9)
STRAIGHT = zigzag(1)


@given(east=st.floats(-5000.0, 5000.0), north=st.floats(-5000.0, 5000.0))
def test_enu_frame_agrees_with_pymap3d(east: float, north: float) -> None:
    lat, lon = geodetic_from_enu(east, north, ORIGIN)
    fast = EnuFrame(ORIGIN).enu(lat, lon)
    assert fast == pytest.approx(enu_from_geodetic(lat, lon, ORIGIN), abs=UM)


@pytest.mark.parametrize("road", [STRAIGHT, SHORT, LONG], ids=["1", "3", "25"])
@given(along=st.floats(-0.2, 1.2), side=st.floats(-300.0, 300.0))
def test_match_on_road_agrees_with_the_reference(
    road: RoadGeometry, along: float, side: float
) -> None:
    """Points around the whole polyline (before, along, past it, up to 300 m off)."""
    east = float(road.east[0] + along * (road.east[-1] - road.east[0])) - side * 0.5
    north = float(road.north[0] + along * (road.north[-1] - road.north[0])) + side * 0.87
    lat, lon = geodetic_from_enu(east, north, ORIGIN)
    s, cross, heading = match_on_road(road, lat, lon)
    s_ref, cross_ref, heading_ref = reference_match(road, lat, lon)
    assert s == pytest.approx(s_ref, abs=UM)
    assert cross == pytest.approx(cross_ref, abs=UM)
    assert heading == pytest.approx(heading_ref, abs=1e-9)


def test_both_paths_are_used() -> None:
    assert len(SHORT.segments) <= SCALAR_SEGMENTS_MAX < len(LONG.segments)
