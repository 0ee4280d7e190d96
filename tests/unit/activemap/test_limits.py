"""Dynamic speed limits over the static ones (services.activemap.limits)."""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.activemap.limits import SpeedLimits, apply_zones
from services.common.rejects import MessageError
from services.contract import Road, SpeedLimitSegment, SpeedLimitUpdate, SpeedLimitZone
from services.contract.scenario import KMH, Scenario
from services.geometry import road_from_scenario

V50 = 50 * KMH


@pytest.fixture
def road(paper_scenario: Scenario) -> Road:
    return road_from_scenario(paper_scenario)


def zone(a: float, b: float, kmh: float, until: float | None = None) -> SpeedLimitZone:
    return SpeedLimitZone(from_m=a, to_m=b, limit_mps=kmh * KMH, until=until)


def segs(road: Road) -> list[tuple[float, float, float]]:
    return [(s.from_m, s.to_m, round(s.limit_mps / KMH, 6)) for s in road.speed_limit]


def test_zones_lower_the_static_limit_until_they_expire(road: Road) -> None:
    limits = SpeedLimits([road])
    limits.apply(
        SpeedLimitUpdate(
            road_id="corridor",
            timestamp=10.0,
            zones=[zone(400, 700, 30, until=100.0), zone(600, 900, 20), zone(1200, 1300, 70)],
        )
    )
    assert segs(limits.road("corridor", 50.0)) == [
        (0.0, 400.0, 50.0),
        (400.0, 600.0, 30.0),
        (600.0, 900.0, 20.0),
        (900.0, 1500.0, 50.0),  # 70 km/h does not raise the static 50
    ]
    # At 100 s the first zone has expired (until is exclusive).
    assert segs(limits.road("corridor", 100.0)) == [
        (0.0, 600.0, 50.0),
        (600.0, 900.0, 20.0),
        (900.0, 1500.0, 50.0),
    ]
    assert limits.road("corridor", 100.0).limit_at(650.0) == pytest.approx(20 * KMH)
    # Everything else of the road is the static data.
    dynamic = limits.road("corridor", 50.0)
    assert dynamic.model_dump(exclude={"speed_limit"}) == road.model_dump(exclude={"speed_limit"})


def test_empty_list_clears_and_newest_wins(road: Road) -> None:
    limits = SpeedLimits([road])
    limits.apply(SpeedLimitUpdate(road_id="corridor", timestamp=1.0, zones=[zone(0, 100, 10)]))
    assert limits.road("corridor", 1.0) != road
    limits.apply(SpeedLimitUpdate(road_id="corridor", timestamp=2.0, zones=[]))
    assert limits.road("corridor", 2.0) == road
    assert limits.road("corridor", None) == road


def test_bad_updates_are_refused_and_change_nothing(road: Road) -> None:
    limits = SpeedLimits([road])
    current = SpeedLimitUpdate(road_id="corridor", timestamp=5.0, zones=[zone(0, 100, 10)])
    limits.apply(current)

    def reason(update: SpeedLimitUpdate) -> str:
        with pytest.raises(MessageError) as info:
            limits.apply(update)
        return info.value.reason

    assert reason(SpeedLimitUpdate(road_id="nowhere", timestamp=9.0, zones=[])) == "unknown-road"
    past_end = SpeedLimitUpdate(road_id="corridor", timestamp=9.0, zones=[zone(1400, 1600, 30)])
    assert reason(past_end) == "outside-road"
    assert reason(SpeedLimitUpdate(road_id="corridor", timestamp=4.0, zones=[])) == (
        "older-than-current"
    )
    assert reason(SpeedLimitUpdate(road_id="corridor", timestamp=5.0, zones=[])) == "duplicate"
    assert limits.current("corridor") == current


zone_st = st.builds(
    lambda a, d, v, until: SpeedLimitZone(
        from_m=a, to_m=min(a + d, 1500.0), limit_mps=v, until=until
    ),
    st.floats(min_value=0.0, max_value=1490.0),
    st.floats(min_value=1.0, max_value=800.0),
    st.floats(min_value=0.0, max_value=40.0),
    st.one_of(st.none(), st.floats(min_value=0.0, max_value=100.0)),
)


@settings(max_examples=150, deadline=None)
@given(
    zones=st.lists(zone_st, max_size=6),
    now=st.floats(min_value=0.0, max_value=100.0),
    probes=st.lists(st.floats(min_value=0.0, max_value=1499.999), min_size=1, max_size=20),
)
def test_limit_is_the_minimum_of_static_and_zones_in_force(
    zones: list[SpeedLimitZone], now: float, probes: list[float]
) -> None:
    static = [
        SpeedLimitSegment(from_m=0.0, to_m=700.0, limit_mps=V50),
        SpeedLimitSegment(from_m=700.0, to_m=1500.0, limit_mps=70 * KMH),
    ]
    road = Road(
        road_id="r",
        length_m=1500.0,
        origin={"lat": 45.0, "lon": 9.0},
        polyline=[(45.0, 9.0), (45.0, 9.02)],
        speed_limit=static,
        min_speed_mps=0.0,
    )
    limits = SpeedLimits([road])
    limits.apply(SpeedLimitUpdate(road_id="r", timestamp=0.0, zones=zones))
    out = limits.road("r", now)
    segments = out.speed_limit
    assert segments[0].from_m == 0.0 and segments[-1].to_m == 1500.0
    for prev, cur in itertools.pairwise(segments):
        assert prev.to_m == cur.from_m and prev.limit_mps != cur.limit_mps
    for s in probes:
        expected = min(
            [seg.limit_mps for seg in static if seg.from_m <= s < seg.to_m]
            + [
                z.limit_mps
                for z in zones
                if z.from_m <= s < z.to_m and (z.until is None or z.until > now)
            ]
        )
        on_edge = any(abs(s - seg.from_m) < 1e-6 for seg in segments)
        if not on_edge:
            assert out.limit_at(s) == expected


def test_apply_zones_keeps_static_segments() -> None:
    static = [
        SpeedLimitSegment(from_m=0.0, to_m=500.0, limit_mps=10.0),
        SpeedLimitSegment(from_m=500.0, to_m=1000.0, limit_mps=20.0),
    ]
    assert apply_zones(static, [], 1000.0) == static
    out = apply_zones(static, [SpeedLimitZone(from_m=400.0, to_m=600.0, limit_mps=15.0)], 1000.0)
    assert [(s.from_m, s.to_m, s.limit_mps) for s in out] == [
        (0.0, 500.0, 10.0),
        (500.0, 600.0, 15.0),
        (600.0, 1000.0, 20.0),
    ]
