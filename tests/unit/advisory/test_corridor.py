"""`Corridor.from_map`: plain-float limits and friction, missing and foreign signal states."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.advisory.corridor import Corridor, friction_profile, limit_profile
from services.common.signal_timing import signal_state_from_plan
from services.contract.scenario import DEFAULT_MU, KMH


def test_lowest_limit_over_a_stretch(kit) -> None:  # type: ignore[no-untyped-def]
    road = kit.road(segments=[(0.0, 500.0, 50.0), (500.0, 1000.0, 30.0), (1000.0, 1500.0, 50.0)])
    limits = limit_profile(road)
    assert limits.min_over(0.0, 400.0) == pytest.approx(50 * KMH)
    assert limits.min_over(400.0, 600.0) == pytest.approx(30 * KMH)
    assert limits.min_over(1000.0, 1500.0) == pytest.approx(50 * KMH)
    assert limits.min_over(0.0, 500.0) == pytest.approx(50 * KMH)  # [a, b) is half-open
    assert limits.min_over(700.0, 700.0) == pytest.approx(30 * KMH)


@given(
    cuts=st.lists(st.floats(1.0, 1499.0), min_size=0, max_size=5, unique=True),
    limits=st.lists(st.floats(20.0, 90.0), min_size=6, max_size=6),
    skip=st.integers(0, 5),
    a=st.floats(-100.0, 1600.0),
    length=st.floats(0.0, 400.0),
)
def test_limit_profile_matches_road_limit_at(  # type: ignore[no-untyped-def]  # noqa: PLR0917
    kit, cuts, limits, skip, a, length
) -> None:
    """The compiled limit is `Road.limit_at` everywhere, gaps between segments included."""
    pts = [0.0, *sorted(cuts), 1500.0]
    segs = [(pts[k], pts[k + 1], limits[k]) for k in range(len(pts) - 1) if k != skip or k == 0]
    road = kit.road(segments=segs)
    prof = limit_profile(road)
    b = a + length
    samples = [a, *(x for x in pts if a < x < b)]
    assert prof.min_over(a, b) == pytest.approx(min(road.limit_at(x) for x in samples))


def test_lowest_friction_and_default(kit) -> None:  # type: ignore[no-untyped-def]
    fr = kit.friction([(100.0, 0.4), (110.0, 0.3), (400.0, 0.6)], cell_m=10.0, default=0.8)
    prof = friction_profile(fr)
    assert prof.min_over(0.0, 100.0) == 0.8
    assert prof.min_over(0.0, 100.1) == 0.4
    assert prof.min_over(50.0, 500.0) == 0.3
    assert prof.min_over(120.0, 400.0) == 0.8
    assert prof.min_over(405.0, 405.0) == 0.6
    assert friction_profile(None).min_over(-5.0, 5000.0) == DEFAULT_MU


def test_from_map_sorts_fills_missing_and_drops_foreign(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(60.0, 0.0, [("green", 30.0), ("red", 30.0)])
    road = kit.road(signals=[("A", 200.0), ("B", 500.0), ("C", 900.0)])
    states = [
        signal_state_from_plan("C", "corridor", 900.0, plan, 0.0),
        signal_state_from_plan("A", "corridor", 200.0, plan, 0.0),
        signal_state_from_plan("X", "elsewhere", 300.0, plan, 0.0),
    ]
    corridor = Corridor.from_map(road, states)
    assert [s.signal_id for s in corridor.signals] == ["A", "B", "C"]
    assert corridor.light_s == (200.0, 500.0, 900.0)
    missing = corridor.signals[1]
    assert missing.stale and missing.events == []
    assert not corridor.lights[1].usable and corridor.lights[0].usable


def test_from_map_rejects_friction_of_another_road(kit) -> None:  # type: ignore[no-untyped-def]
    fr = kit.friction([]).model_copy(update={"road_id": "other"})
    with pytest.raises(ValueError, match="friction profile is for road 'other'"):
        Corridor.from_map(kit.road(), [], fr)
