"""SPaT publication rule, epochs and shifted plans (`simulator.spat_feed`)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from services.common.signal_timing import plan_events
from services.contract.models import FixedTimePlan, PlanPhase
from services.contract.scenario import Scenario
from simulator.signals import controllers_from_scenario
from simulator.spat_feed import (
    SOURCE,
    SpatFeed,
    common_cycle_s,
    epoch_after,
    shifted_plan,
)

from .conftest import ScenarioFactory


def test_common_cycle_of_the_paper_road(paper_scenario: Scenario) -> None:
    assert common_cycle_s(s.cycle_s for s in paper_scenario.signals) == 75.0


def test_common_cycle_is_the_least_common_multiple() -> None:
    assert common_cycle_s([60.0, 90.0]) == 180.0
    assert common_cycle_s([60.5, 60.5]) == 60.5
    assert common_cycle_s([0.25, 0.2]) == 1.0


def test_no_common_cycle_when_too_long_or_not_whole_milliseconds() -> None:
    assert common_cycle_s([]) is None
    assert common_cycle_s([61.0, 67.0]) is None  # 4087 s > 240 s
    assert common_cycle_s([61.0, 67.0], limit_s=5000.0) == 4087.0
    assert common_cycle_s([60.0001]) is None
    assert common_cycle_s([math.pi]) is None


@given(st.lists(st.integers(min_value=1, max_value=120_000), min_size=1, max_size=5))
def test_common_cycle_is_a_multiple_of_every_cycle(cycles_ms: list[int]) -> None:
    cycles = [ms / 1000 for ms in cycles_ms]
    c = common_cycle_s(cycles)
    if c is None:
        assert math.lcm(*cycles_ms) > 240_000
        return
    assert c <= 240.0
    for cycle in cycles:
        ratio = c / cycle
        assert abs(ratio - round(ratio)) < 1e-9


@given(
    st.floats(min_value=-1e5, max_value=1e6, allow_nan=False),
    st.sampled_from([None, 1.0, 75.0, 180.0, 0.3]),
)
def test_epoch_after_is_the_first_multiple_at_or_after(t: float, cycle: float | None) -> None:
    e = epoch_after(t, cycle)
    assert e >= t - 1e-6 * max(1.0, abs(t))
    if cycle is None:
        assert e == t
    else:
        k = e / cycle
        assert abs(k - round(k)) < 1e-9
        assert e - cycle < t


def _plan(durations: list[float], colours: list[str], offset: float) -> FixedTimePlan:
    phases = [PlanPhase(state=c, duration_s=d) for c, d in zip(colours, durations, strict=True)]
    return FixedTimePlan(cycle_s=sum(durations), offset_s=offset, phases=phases)


plans = st.integers(min_value=2, max_value=4).flatmap(
    lambda n: st.tuples(
        st.lists(st.integers(min_value=2, max_value=60), min_size=n, max_size=n),
        st.lists(st.sampled_from(["green", "yellow", "red"]), min_size=n, max_size=n).filter(
            lambda cs: len(set(cs)) > 1
        ),
        st.integers(min_value=-100, max_value=100),
    )
)


@settings(max_examples=60, deadline=None)
@given(plans, st.floats(min_value=0.0, max_value=5000.0), st.floats(min_value=0.0, max_value=400.0))
def test_a_shifted_plan_is_the_same_timing_moved_by_the_epoch(
    spec: tuple[list[int], list[str], int], epoch: float, t: float
) -> None:
    durations, colours, offset = spec
    plan = _plan([float(d) for d in durations], colours, float(offset))
    moved = shifted_plan(plan, epoch)
    assert 0.0 <= moved.offset_s <= moved.cycle_s or moved is plan
    here = plan_events(plan, t)
    there = plan_events(moved, t + epoch)
    assert [e.state for e in here] == [e.state for e in there]
    for a, b in zip(here, there, strict=True):
        assert a.min_end is not None and b.min_end is not None
        assert abs((a.min_end + epoch) - b.min_end) < 1e-6


def test_an_epoch_of_whole_cycles_keeps_the_plan(paper_scenario: Scenario) -> None:
    for spec in paper_scenario.signals:
        plan = spec.plan()
        assert shifted_plan(plan, 150.0) is plan
        assert shifted_plan(plan, 0.0) is plan
        assert shifted_plan(plan, 10.0).offset_s == (plan.offset_s + 10.0) % plan.cycle_s


def test_every_light_publishes_first_then_on_phase_changes_and_refreshes(
    make_one_light: ScenarioFactory,
) -> None:
    scen = make_one_light([("green", 10.0), ("red", 20.0)], offset_s=0.0)
    feed = SpatFeed(controllers_from_scenario(scen), refresh_s=1.0)
    first = feed.updates(0.0)
    assert [u.signal_id for u in first] == ["TL"]
    assert first[0].timestamp == 0.0 and first[0].source == SOURCE
    assert first[0].plan == scen.signals[0].plan()
    assert feed.updates(0.5) == []  # same phase, within the refresh
    assert [u.timestamp for u in feed.updates(1.0)] == [1.0]  # refresh
    assert feed.updates(1.9) == []
    changed = feed.updates(10.0)  # green -> red at 10 s
    assert [u.events[0].state for u in changed] == ["red"]
    assert feed.updates(10.0) == []  # one update per timestamp
    assert feed.updates(5.0) == []  # never backwards


def test_epoch_stamps_and_a_new_epoch_publishes_again(make_one_light: ScenarioFactory) -> None:
    scen = make_one_light([("green", 10.0), ("red", 20.0)])
    feed = SpatFeed(controllers_from_scenario(scen), refresh_s=1.0, epoch_s=300.0)
    (u,) = feed.updates(2.0)
    assert u.timestamp == 302.0
    assert u.events[0].state == "green" and u.events[0].min_end == 310.0
    feed.set_epoch(330.0, 0.0)
    assert feed.epoch_s == 330.0
    (v,) = feed.updates(0.0)
    assert v.timestamp == 330.0 and v.events[0].state == "green"


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.integers(min_value=1, max_value=7), min_size=1, max_size=200),
    st.sampled_from([0.5, 1.0, 2.0]),
)
def test_the_feed_publishes_exactly_when_the_in_process_edge_refreshes(
    paper_scenario: Scenario, gaps: list[int], refresh: float
) -> None:
    """The in-process edge rebuilds a signal's state at a sample time when its phase changed
    or `refresh` passed (`FixedTimeController.signal_state`); the feed publishes then too."""
    truth = controllers_from_scenario(paper_scenario, refresh)
    feed = SpatFeed(controllers_from_scenario(paper_scenario, refresh), refresh)
    before = {c.signal_id: c.signal_state(0.0) for c in truth}
    assert {u.signal_id for u in feed.updates(0.0)} == set(before)
    k = 0
    for gap in gaps:
        k += gap
        t = k * 0.1
        rebuilt = set()
        for c in truth:
            state = c.signal_state(t)
            if state is not before[c.signal_id]:
                rebuilt.add(c.signal_id)
            before[c.signal_id] = state
        published = feed.updates(t)
        assert {u.signal_id for u in published} == rebuilt, t
        for u in published:
            assert u.timestamp == t
            assert u.events == before[u.signal_id].events
