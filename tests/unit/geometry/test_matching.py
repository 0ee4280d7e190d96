"""Map matching (the paper's Localization block): GPS fix -> (road, s, lateral, heading error),
on the paper's straight road and on a curved polyline; off-road cases."""

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.contract import LatLon, Road
from services.contract.scenario import Scenario
from services.geometry import MapMatch, MapMatcher, MatchLimits, RoadGeometry, road_from_scenario
from services.geometry.road import geodetic_from_enu

MM = 1e-3
RADIUS_M = 200.0
STEP_M = 5.0
ORIGIN = LatLon(lat=45.503, lon=9.156)


def _quarter_circle_enu() -> list[tuple[float, float]]:
    """A right-hand bend: from the origin heading north to heading east, radius 200 m, centre
    (200, 0) m, sampled every 5 m of arc (and its end)."""
    arc = RADIUS_M * math.pi / 2.0
    arcs = [k * STEP_M for k in range(int(arc // STEP_M) + 1)]
    if arc - arcs[-1] > 1e-9:
        arcs.append(arc)
    return [
        (RADIUS_M - RADIUS_M * math.cos(a / RADIUS_M), RADIUS_M * math.sin(a / RADIUS_M))
        for a in arcs
    ]


BEND_ENU = _quarter_circle_enu()
BEND_S = [0.0]
for _a, _b in itertools.pairwise(BEND_ENU):
    BEND_S.append(BEND_S[-1] + math.dist(_a, _b))
"""Polyline abscissa of each vertex: cumulative chord length, computed here in plain ENU."""


def _fix(east: float, north: float, origin: LatLon = ORIGIN) -> tuple[float, float]:
    return geodetic_from_enu(east, north, origin)


@pytest.fixture(scope="module")
def bend() -> RoadGeometry:
    road = Road(
        road_id="bend",
        length_m=BEND_S[-1],
        origin=ORIGIN,
        polyline=[_fix(e, n) for e, n in BEND_ENU],
        speed_limit=[{"from_m": 0.0, "to_m": BEND_S[-1], "limit_mps": 13.9}],
        min_speed_mps=0.0,
    )
    return RoadGeometry.from_road(road)


@pytest.fixture(scope="module")
def corridor(paper_scenario: Scenario) -> RoadGeometry:
    return RoadGeometry.from_road(road_from_scenario(paper_scenario))


def _match(geom: RoadGeometry, *fix: float | None, **kw: float | None) -> MapMatch | None:
    return MapMatcher([geom]).match(*fix, **kw)  # type: ignore[arg-type]


def test_bend_is_what_the_test_means(bend: RoadGeometry) -> None:
    assert len(BEND_ENU) == 64
    assert BEND_S[-1] == pytest.approx(RADIUS_M * math.pi / 2.0, abs=0.01)  # chords < arc
    assert bend.scale == pytest.approx(1.0, abs=1e-9)
    assert list(bend.s_at_vertex) == pytest.approx(BEND_S, abs=MM)


# --- position_at then match returns the same s --------------------------------------------


@settings(max_examples=150, deadline=None)
@given(s=st.floats(min_value=0.0, max_value=1500.0))
def test_straight_road_round_trip(corridor: RoadGeometry, s: float) -> None:
    lat, lon, heading = corridor.position_at(s)
    m = MapMatcher([corridor]).match(lat, lon, heading, 11.0)
    assert m is not None
    assert m.road_id == "corridor"
    assert m.s_m == pytest.approx(s, abs=MM)
    assert abs(m.lateral_m) < MM
    assert abs(m.heading_error_deg) < 1e-6


@settings(max_examples=150, deadline=None)
@given(s=st.floats(min_value=0.0, max_value=BEND_S[-1]))
def test_curved_polyline_round_trip(bend: RoadGeometry, s: float) -> None:
    lat, lon, heading = bend.position_at(s)
    m = MapMatcher([bend]).match(lat, lon, heading, 11.0)
    assert m is not None
    assert m.s_m == pytest.approx(s, abs=MM)
    assert abs(m.lateral_m) < MM
    # At a vertex position_at and match may take either neighbouring segment (1.43 deg apart).
    assert abs(m.heading_error_deg) <= math.degrees(STEP_M / RADIUS_M) + 1e-6


@pytest.mark.parametrize("k", range(0, len(BEND_ENU)))
def test_vertices_match_to_their_polyline_abscissa(bend: RoadGeometry, k: int) -> None:
    m = _match(bend, *_fix(*BEND_ENU[k]))
    assert m is not None
    assert m.s_m == pytest.approx(BEND_S[k], abs=MM)
    assert abs(m.lateral_m) < MM


@pytest.mark.parametrize("k", range(0, len(BEND_ENU) - 1, 7))
@pytest.mark.parametrize("offset", [-8.0, -2.0, 0.0, 3.0, 12.0])
def test_chord_points_match_to_abscissa_and_signed_offset(
    bend: RoadGeometry, k: int, offset: float
) -> None:
    """A point `offset` m left (+) or right (-) of the middle of chord k."""
    (e0, n0), (e1, n1) = BEND_ENU[k], BEND_ENU[k + 1]
    length = math.dist((e0, n0), (e1, n1))
    left = (-(n1 - n0) / length, (e1 - e0) / length)
    east = (e0 + e1) / 2.0 + offset * left[0]
    north = (n0 + n1) / 2.0 + offset * left[1]
    heading = math.degrees(math.atan2(e1 - e0, n1 - n0)) % 360.0
    m = _match(bend, *_fix(east, north), heading, 10.0)
    assert m is not None
    assert m.s_m == pytest.approx(BEND_S[k] + length / 2.0, abs=MM)
    assert m.lateral_m == pytest.approx(offset, abs=MM)
    assert abs(m.heading_error_deg) < 1e-6


def test_outside_of_a_right_bend_is_left(bend: RoadGeometry) -> None:
    """The bend turns right around (200, 0): its outside is to the left of travel (+)."""
    theta = math.radians(45.0)
    for radius, sign in ((RADIUS_M + 6.0, 1.0), (RADIUS_M - 6.0, -1.0)):
        east = RADIUS_M - radius * math.cos(theta)
        north = radius * math.sin(theta)
        m = _match(bend, *_fix(east, north))
        assert m is not None
        assert m.lateral_m * sign == pytest.approx(6.0, abs=0.02)
        assert m.s_m == pytest.approx(RADIUS_M * theta, abs=0.05)


# --- the straight road: offsets, heading and the ends --------------------------------------


@settings(max_examples=100, deadline=None)
@given(
    s=st.floats(min_value=0.0, max_value=1500.0), offset=st.floats(min_value=-14.9, max_value=14.9)
)
def test_straight_road_lateral_offset(corridor: RoadGeometry, s: float, offset: float) -> None:
    """The corridor runs due east, so north is left: lateral = north offset."""
    m = _match(corridor, *_fix(s, offset, corridor.origin), 90.0, 10.0)
    assert m is not None
    assert m.s_m == pytest.approx(s, abs=MM)
    assert m.lateral_m == pytest.approx(offset, abs=MM)


def test_lateral_sign_is_positive_to_the_left(corridor: RoadGeometry) -> None:
    north = _match(corridor, *_fix(700.0, 5.0, corridor.origin), 90.0, 10.0)
    south = _match(corridor, *_fix(700.0, -5.0, corridor.origin), 90.0, 10.0)
    assert north is not None and south is not None
    assert north.lateral_m == pytest.approx(5.0, abs=MM)
    assert south.lateral_m == pytest.approx(-5.0, abs=MM)


@pytest.mark.parametrize("distance", [15.5, 30.0, 100.0, -30.0])
def test_a_fix_far_from_the_road_is_off_road(
    corridor: RoadGeometry, bend: RoadGeometry, distance: float
) -> None:
    assert _match(corridor, *_fix(700.0, distance, corridor.origin), 90.0, 10.0) is None
    theta = math.radians(30.0)
    east = RADIUS_M - (RADIUS_M + distance) * math.cos(theta)
    north = (RADIUS_M + distance) * math.sin(theta)
    assert _match(bend, *_fix(east, north)) is None


def test_a_fix_just_inside_the_lateral_limit_is_on_road(corridor: RoadGeometry) -> None:
    assert _match(corridor, *_fix(700.0, 14.5, corridor.origin), 90.0, 10.0) is not None


@pytest.mark.parametrize(
    ("heading", "speed", "on_road"),
    [
        (270.0, 10.0, False),  # the wrong way, moving
        (270.0, None, False),  # speed unknown counts as moving
        (270.0, 1.0, False),  # at the threshold the heading counts
        (270.0, 0.99, True),  # slow: heading ignored (GNSS course is noise when stopped)
        (270.0, 0.0, True),
        (None, 10.0, True),  # no heading: nothing to check
        (149.0, 10.0, True),  # 59 deg off
        (151.0, 10.0, False),  # 61 deg off
        (31.0, 10.0, True),
        (29.0, 10.0, False),
    ],
)
def test_heading_the_wrong_way(
    corridor: RoadGeometry, heading: float | None, speed: float | None, on_road: bool
) -> None:
    m = MapMatcher([corridor]).match(*_fix(700.0, 2.0, corridor.origin), heading, speed)
    assert (m is not None) == on_road
    if m is not None:
        assert m.s_m == pytest.approx(700.0, abs=MM)


@pytest.mark.parametrize(
    ("road_heading", "fix_heading", "error"),
    [(90.0, 100.0, 10.0), (90.0, 80.0, -10.0), (90.0, 90.0, 0.0)],
)
def test_heading_error_sign(
    paper_scenario: Scenario, road_heading: float, fix_heading: float, error: float
) -> None:
    spec = paper_scenario.road.model_copy(update={"heading_deg": road_heading})
    geom = RoadGeometry.from_road(
        road_from_scenario(paper_scenario.model_copy(update={"road": spec}))
    )
    m = _match(geom, *geom.position_at(500.0)[:2], fix_heading, 10.0)
    assert m is not None
    assert m.heading_error_deg == pytest.approx(error, abs=1e-6)


def test_heading_error_wraps_around_north(bend: RoadGeometry) -> None:
    """The bend starts heading (nearly) north: a course of 359 deg is a little left of it,
    not 358 deg off."""
    (e0, n0), (e1, n1) = BEND_ENU[0], BEND_ENU[1]
    first = math.degrees(math.atan2(e1 - e0, n1 - n0))  # half the 1.43 deg chord angle
    assert 0.7 < first < 0.75
    m = _match(bend, *bend.position_at(1.0)[:2], 359.0, 10.0)
    assert m is not None
    assert m.heading_error_deg == pytest.approx(-1.0 - first, abs=1e-6)
    m = _match(bend, *bend.position_at(1.0)[:2], 2.0, 10.0)
    assert m is not None
    assert m.heading_error_deg == pytest.approx(2.0 - first, abs=1e-6)


@pytest.mark.parametrize(
    ("east", "expected_s"),
    [(-25.0, None), (-10.0, 0.0), (0.0, 0.0), (1500.0, 1500.0), (1510.0, 1500.0), (1525.0, None)],
)
def test_before_the_start_and_past_the_end(
    corridor: RoadGeometry, east: float, expected_s: float | None
) -> None:
    """Up to 20 m beyond an end still matches (clamped to the end), farther is off-road."""
    m = _match(corridor, *_fix(east, 1.0, corridor.origin), 90.0, 10.0)
    if expected_s is None:
        assert m is None
    else:
        assert m is not None
        assert m.s_m == pytest.approx(expected_s, abs=MM)


def test_before_the_start_of_the_bend(bend: RoadGeometry) -> None:
    """The bend starts heading north: 25 m south of its start is off-road, 10 m is s = 0."""
    assert _match(bend, *_fix(0.0, -25.0)) is None
    m = _match(bend, *_fix(0.0, -10.0))
    assert m is not None and m.s_m == 0.0


def test_custom_limits(corridor: RoadGeometry) -> None:
    strict = MapMatcher([corridor], MatchLimits(max_lateral_m=3.0, max_overshoot_m=0.0))
    assert strict.match(*_fix(700.0, 4.0, corridor.origin)) is None
    assert strict.match(*_fix(700.0, 2.0, corridor.origin)) is not None
    assert strict.match(*_fix(-1.0, 0.0, corridor.origin)) is None
    lax = MapMatcher([corridor], MatchLimits(max_heading_error_deg=179.0))
    assert lax.match(*_fix(700.0, 0.0, corridor.origin), 268.0, 10.0) is not None


def test_the_nearest_of_several_roads_wins(corridor: RoadGeometry, bend: RoadGeometry) -> None:
    matcher = MapMatcher([corridor, bend])
    assert set(matcher.roads) == {"corridor", "bend"}
    on_bend = matcher.match(*bend.position_at(150.0)[:2])
    assert on_bend is not None and on_bend.road_id == "bend"
    assert on_bend.s_m == pytest.approx(150.0, abs=MM)
    on_corridor = matcher.match(*corridor.position_at(900.0)[:2])
    assert on_corridor is not None and on_corridor.road_id == "corridor"
    # Near the shared origin both roads are candidates: the one the fix is closest to wins.
    m = matcher.match(*_fix(8.0, 0.5))
    assert m is not None and m.road_id == "corridor"
    m = matcher.match(*_fix(0.5, 8.0))
    assert m is not None and m.road_id == "bend"


def test_no_roads_no_match() -> None:
    assert MapMatcher([]).match(45.0, 9.0, 0.0, 10.0) is None
