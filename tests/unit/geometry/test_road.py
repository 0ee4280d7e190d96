"""WGS84 <-> local ENU and roads as paths with abscissa s (services.geometry.road)."""

import itertools
import math

import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.contract import LatLon, Road
from services.contract.scenario import KMH, Scenario
from services.geometry import RoadGeometry, road_from_scenario
from services.geometry.road import enu_from_geodetic, geodetic_from_enu

MM = 1e-3
GEO = settings(max_examples=150, deadline=None)

origins = st.builds(
    LatLon,
    lat=st.sampled_from([0.0, 45.503, -33.9, 60.0, 70.0, -75.0, 80.0, 85.0, 89.0])
    | st.floats(min_value=-89.0, max_value=89.0),
    lon=st.sampled_from([0.0, 9.156, -179.99, 179.99, 151.2]) | st.floats(-180.0, 180.0),
)
offsets = st.floats(min_value=-5000.0, max_value=5000.0)


def _ground_distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Distance between two nearby height-0 points, m (pymap3d, independent of the module)."""
    e, n, u = pymap3d.geodetic2enu(lat2, lon2, 0.0, lat1, lon1, 0.0)
    return math.sqrt(e * e + n * n + u * u)


def _angle_between(a_deg: float, b_deg: float) -> float:
    """Smallest absolute difference of two directions, deg."""
    return abs((a_deg - b_deg + 180.0) % 360.0 - 180.0)


@GEO
@given(origin=origins, east=offsets, north=offsets)
def test_enu_to_wgs84_and_back_to_the_millimetre(origin: LatLon, east: float, north: float) -> None:
    lat, lon = geodetic_from_enu(east, north, origin)
    assert -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0
    e2, n2 = enu_from_geodetic(lat, lon, origin)
    assert math.hypot(e2 - east, n2 - north) < MM


@GEO
@given(origin=origins, east=offsets, north=offsets)
def test_wgs84_to_enu_and_back_to_the_millimetre(origin: LatLon, east: float, north: float) -> None:
    # A ground point a few km from the origin, placed with pymap3d directly.
    lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, origin.lat, origin.lon, 0.0)
    e, n = enu_from_geodetic(lat, lon, origin)
    lat2, lon2 = geodetic_from_enu(e, n, origin)
    assert _ground_distance_m(lat, lon, lat2, lon2) < MM


@GEO
@given(origin=origins, east=offsets, north=offsets)
def test_enu_is_a_metric_frame(origin: LatLon, east: float, north: float) -> None:
    """ENU distance from the origin is the ground distance, to well under a millimetre per km."""
    lat, lon = geodetic_from_enu(east, north, origin)
    ground = _ground_distance_m(origin.lat, origin.lon, lat, lon)
    assert abs(ground - math.hypot(east, north)) < 5e-3  # curvature: d^3 / (8 R^2) < 0.4 mm


def test_origin_maps_to_zero() -> None:
    o = LatLon(lat=45.503, lon=9.156)
    assert enu_from_geodetic(o.lat, o.lon, o) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert geodetic_from_enu(0.0, 0.0, o) == pytest.approx((o.lat, o.lon), abs=1e-12)


def test_east_and_north_point_the_right_way() -> None:
    o = LatLon(lat=45.0, lon=9.0)
    lat_n, lon_n = geodetic_from_enu(0.0, 1000.0, o)
    lat_e, lon_e = geodetic_from_enu(1000.0, 0.0, o)
    assert lat_n > o.lat and lon_n == pytest.approx(o.lon, abs=1e-12)
    assert lon_e > o.lon and lat_e < o.lat  # a straight line east leaves the parallel southward
    # 1000 m north is about 1000 / 111 132 deg of latitude at 45 deg
    assert (lat_n - o.lat) * 111_132.0 == pytest.approx(1000.0, rel=2e-3)


# --- the paper's straight road --------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_road(paper_scenario: Scenario) -> Road:
    return road_from_scenario(paper_scenario)


def test_paper_road_from_scenario(paper_road: Road, paper_scenario: Scenario) -> None:
    assert paper_road.road_id == "corridor"
    assert paper_road.length_m == 1500.0
    assert paper_road.origin == paper_scenario.origin
    assert len(paper_road.polyline) == 2
    assert paper_road.polyline[0] == (45.503, 9.156)
    end_e, end_n = enu_from_geodetic(*paper_road.polyline[1], paper_road.origin)
    assert (end_e, end_n) == pytest.approx((1500.0, 0.0), abs=MM)  # heading 90: due east
    [limit] = paper_road.speed_limit
    assert (limit.from_m, limit.to_m) == (0.0, 1500.0)
    assert limit.limit_mps == pytest.approx(50.0 / 3.6)
    assert paper_road.min_speed_mps == pytest.approx(20.0 * KMH)
    assert [(s.signal_id, s.s_m) for s in paper_road.signals] == [
        ("TL1", 300.0),
        ("TL2", 650.0),
        ("TL3", 1000.0),
        ("TL4", 1350.0),
    ]


@settings(max_examples=100, deadline=None)
@given(s=st.floats(min_value=0.0, max_value=1500.0))
def test_paper_road_position_at(paper_road: Road, s: float) -> None:
    geom = RoadGeometry.from_road(paper_road)
    lat, lon, heading = geom.position_at(s)
    e, n = enu_from_geodetic(lat, lon, paper_road.origin)
    assert (e, n) == pytest.approx((s, 0.0), abs=MM)
    assert heading == pytest.approx(90.0, abs=1e-9)
    assert _ground_distance_m(paper_road.origin.lat, paper_road.origin.lon, lat, lon) == (
        pytest.approx(s, abs=MM)
    )


def test_position_at_clamps_to_the_ends(paper_road: Road) -> None:
    geom = RoadGeometry.from_road(paper_road)
    assert geom.position_at(-50.0) == geom.position_at(0.0)
    assert geom.position_at(1e6) == geom.position_at(1500.0)
    lat, lon, _ = geom.position_at(0.0)
    assert (lat, lon) == pytest.approx((45.503, 9.156), abs=1e-12)


@pytest.mark.parametrize(
    ("heading", "east", "north"),
    [(0.0, 0.0, 1.0), (90.0, 1.0, 0.0), (180.0, 0.0, -1.0), (270.0, -1.0, 0.0), (30.0, 0.5, 0.866)],
)
def test_straight_road_follows_heading(
    paper_scenario: Scenario, heading: float, east: float, north: float
) -> None:
    spec = paper_scenario.road.model_copy(update={"heading_deg": heading})
    road = road_from_scenario(paper_scenario.model_copy(update={"road": spec}))
    geom = RoadGeometry.from_road(road)
    e, n, h = geom.enu_at(1000.0)
    assert (e, n) == pytest.approx((1000.0 * east, 1000.0 * north), abs=0.5)
    assert 0.0 <= h < 360.0
    assert _angle_between(h, heading) < 1e-6


# --- polylines ------------------------------------------------------------------------------

ORIGIN = LatLon(lat=45.503, lon=9.156)


def _road(points_enu: list[tuple[float, float]], length_m: float | None = None) -> Road:
    polyline = [geodetic_from_enu(e, n, ORIGIN) for e, n in points_enu]
    chords = [math.dist(a, b) for a, b in itertools.pairwise(points_enu)]
    length = sum(chords) if length_m is None else length_m
    return Road(
        road_id="bend",
        length_m=length,
        origin=ORIGIN,
        polyline=polyline,
        speed_limit=[{"from_m": 0.0, "to_m": length, "limit_mps": 10.0}],
        min_speed_mps=0.0,
    )


def test_polyline_vertices_are_at_their_cumulative_length() -> None:
    pts = [(0.0, 0.0), (0.0, 100.0), (50.0, 100.0), (50.0, 300.0)]
    geom = RoadGeometry.from_road(_road(pts))
    assert geom.length_m == pytest.approx(350.0, abs=MM)
    for s, (e, n) in [(0.0, pts[0]), (100.0, pts[1]), (150.0, pts[2])]:
        assert geom.enu_at(s)[:2] == pytest.approx((e, n), abs=MM)
    # The heading is the one of the segment s lies on (at a vertex, either neighbour's).
    for s, heading in [(0.0, 0.0), (99.99, 0.0), (100.01, 90.0), (149.99, 90.0), (150.01, 0.0)]:
        assert _angle_between(geom.enu_at(s)[2], heading) < 1e-6
    assert geom.enu_at(125.0)[:2] == pytest.approx((25.0, 100.0), abs=MM)
    assert geom.enu_at(350.0)[:2] == pytest.approx(pts[3], abs=MM)


def test_polyline_abscissa_is_scaled_to_the_declared_length() -> None:
    """When a polyline's length differs from `length_m`, s is scaled (s = s_geom * L / L_geom)."""
    pts = [(0.0, 0.0), (0.0, 100.0), (100.0, 100.0)]
    geom = RoadGeometry.from_road(_road(pts, length_m=100.0))
    assert geom.scale == pytest.approx(0.5, rel=1e-9)
    assert geom.enu_at(50.0)[:2] == pytest.approx(pts[1], abs=MM)
    assert geom.enu_at(100.0)[:2] == pytest.approx(pts[2], abs=MM)


def test_repeated_vertices_are_refused() -> None:
    with pytest.raises(ValueError, match="repeated vertices"):
        RoadGeometry.from_road(_road([(0.0, 0.0), (0.0, 10.0), (0.0, 10.0)], length_m=10.0))
