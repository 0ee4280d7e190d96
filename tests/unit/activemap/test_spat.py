"""SPaT validation, staleness and plan extrapolation (services.activemap.spat).

The expected phases of the paper's four lights are computed by hand from the scenario
(`scenarios/paper-corridor-4tl.json`, all on a 75 s cycle):

    TL1 offset  0: green 40, red 35  -> green [0, 40),   red [40, 75),  green [75, 115) ...
    TL2 offset 18: green 35, red 40  -> red [-22, 18),  green [18, 53), red [53, 93) ...
    TL3 offset  5: green 35, red 40  -> green [5, 40),   red [40, 80),  green [80, 115) ...
    TL4 offset 50: green 40, red 35  -> green [-25, 15), red [15, 50),  green [50, 90) ...
"""

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.activemap.spat import MIN_FUTURE_BOUNDARIES, SignalSite, SpatTable, events_at
from services.common.rejects import MessageError
from services.contract import FixedTimePlan, MovementEvent, PlanPhase, SpatUpdate
from services.contract.scenario import Scenario

# (state, start, end) of each light's phases from t = 10 s, by hand (see module docstring).
HAND_AT_10: dict[str, list[tuple[str, float, float]]] = {
    "TL1": [
        ("green", 0, 40),
        ("red", 40, 75),
        ("green", 75, 115),
        ("red", 115, 150),
        ("green", 150, 190),
        ("red", 190, 225),
    ],
    "TL2": [
        ("red", -22, 18),
        ("green", 18, 53),
        ("red", 53, 93),
        ("green", 93, 128),
        ("red", 128, 168),
        ("green", 168, 203),
    ],
    "TL3": [
        ("green", 5, 40),
        ("red", 40, 80),
        ("green", 80, 115),
        ("red", 115, 155),
        ("green", 155, 190),
        ("red", 190, 230),
    ],
    "TL4": [
        ("green", -25, 15),
        ("red", 15, 50),
        ("green", 50, 90),
        ("red", 90, 125),
        ("green", 125, 165),
        ("red", 165, 200),
    ],
}


def triples(events: list[MovementEvent]) -> list[tuple[str, float | None, float | None]]:
    return [(e.state, e.start, e.end) for e in events]


def table_of(scenario: Scenario, timeout_s: float = 2.0, boundaries: int = 6) -> SpatTable:
    sites = [SignalSite(s.id, scenario.road.id, s.s_m) for s in scenario.signals]
    return SpatTable(sites, timeout_s, boundaries)


def plans(scenario: Scenario) -> dict[str, FixedTimePlan]:
    return {s.id: s.plan() for s in scenario.signals}


def only_current(plan: FixedTimePlan, t: float) -> list[MovementEvent]:
    """What a minimal controller sends: the current phase only, from the plan by hand."""
    u = (t - plan.offset_s) % plan.cycle_s
    acc = 0.0
    for phase in plan.phases:
        if u < acc + phase.duration_s:
            start = t - (u - acc)
            end = start + phase.duration_s
            return [MovementEvent(state=phase.state, start=start, min_end=end, likely_end=end)]
        acc += phase.duration_s
    last = plan.phases[-1]  # u rounded up to the cycle length
    start = t - (u - (plan.cycle_s - last.duration_s))
    end = start + last.duration_s
    return [MovementEvent(state=last.state, start=start, min_end=end, likely_end=end)]


@pytest.mark.parametrize("signal_id", ["TL1", "TL2", "TL3", "TL4"])
def test_plan_fills_in_phases_of_the_paper_lights(paper_scenario: Scenario, signal_id: str) -> None:
    table = table_of(paper_scenario)
    plan = plans(paper_scenario)[signal_id]
    update = SpatUpdate(
        signal_id=signal_id, timestamp=10.0, events=only_current(plan, 10.0), plan=plan
    )
    table.accept(update, received_at=10.0)
    state = table.state(signal_id, 10.0)
    assert not state.stale
    assert triples(state.events) == [(s, float(a), float(b)) for s, a, b in HAND_AT_10[signal_id]]
    assert state.s_m == next(s.s_m for s in paper_scenario.signals if s.id == signal_id)
    assert state.road_id == "corridor"
    assert state.plan == plan


@pytest.mark.parametrize("signal_id", ["TL1", "TL2", "TL3", "TL4"])
def test_boundaries_stay_known_as_time_passes(paper_scenario: Scenario, signal_id: str) -> None:
    """Hours after the update, the plan still lists at least three future boundaries, and
    the current phase is the one the hand computation gives (phases repeat every 75 s)."""
    table = table_of(paper_scenario, timeout_s=1e9, boundaries=MIN_FUTURE_BOUNDARIES)
    plan = plans(paper_scenario)[signal_id]
    table.accept(
        SpatUpdate(signal_id=signal_id, timestamp=10.0, events=only_current(plan, 10.0), plan=plan),
        received_at=10.0,
    )
    for now in (10.0, 39.9, 40.0, 74.99, 1234.5, 7210.0):
        events = table.state(signal_id, now).events
        ends = [e.end for e in events]
        assert sum(1 for end in ends if end is not None and end > now) >= 3
        first = events[0]
        assert first.start is not None and first.end is not None
        assert first.start <= now < first.end
        # The hand table repeats with period 75 s: shift now back into [10, 85).
        k = math.floor((now - 10.0) / 75.0)
        hand = [(s, a + 75 * k, b + 75 * k) for s, a, b in HAND_AT_10[signal_id]]
        current = next((s, a, b) for s, a, b in hand if a <= now < b)
        assert (first.state, first.start, first.end) == pytest.approx(current)


def test_events_without_plan_are_kept_and_pruned(paper_scenario: Scenario) -> None:
    table = table_of(paper_scenario, timeout_s=100.0)
    events = [
        MovementEvent(state="red", start=0.0, min_end=20.0, max_end=25.0, likely_end=22.0),
        MovementEvent(state="green", start=22.0, min_end=50.0),
        MovementEvent(state="red", start=50.0, min_end=None),
    ]
    table.accept(SpatUpdate(signal_id="TL1", timestamp=5.0, events=events), received_at=5.0)
    assert table.state("TL1", 5.0).events == events
    assert table.state("TL1", 21.9).events == events  # likely_end 22 not reached yet
    assert table.state("TL1", 22.0).events == events[1:]  # ended at 22: dropped
    assert table.state("TL1", 60.0).events == events[2:]  # open-ended phase stays


def test_plan_is_appended_after_given_events() -> None:
    plan = FixedTimePlan(
        cycle_s=60.0,
        offset_s=0.0,
        phases=[PlanPhase(state="green", duration_s=30.0), PlanPhase(state="red", duration_s=30.0)],
    )
    given_events = [
        MovementEvent(state="green", start=0.0, min_end=30.0, likely_end=30.0),
        MovementEvent(state="red", start=30.0, min_end=60.0, likely_end=60.0),
    ]
    out = events_at(given_events, plan, now=10.0, future_boundaries=4)
    assert triples(out) == [
        ("green", 0.0, 30.0),
        ("red", 30.0, 60.0),
        ("green", 60.0, 90.0),
        ("red", 90.0, 120.0),
    ]


def test_plan_colour_matching_last_event_is_merged() -> None:
    """A controller whose last event ends inside a plan phase of the same colour."""
    plan = FixedTimePlan(
        cycle_s=60.0,
        offset_s=0.0,
        phases=[PlanPhase(state="green", duration_s=30.0), PlanPhase(state="red", duration_s=30.0)],
    )
    given_events = [MovementEvent(state="green", start=0.0, min_end=20.0, likely_end=25.0)]
    out = events_at(given_events, plan, now=10.0, future_boundaries=3)
    assert triples(out) == [("green", 0.0, 30.0), ("red", 30.0, 60.0), ("green", 60.0, 90.0)]


def test_open_ended_event_stops_the_extension() -> None:
    plan = FixedTimePlan(
        cycle_s=60.0,
        offset_s=0.0,
        phases=[PlanPhase(state="green", duration_s=30.0), PlanPhase(state="red", duration_s=30.0)],
    )
    given_events = [MovementEvent(state="dark", start=0.0, min_end=None)]
    assert events_at(given_events, plan, now=10.0) == given_events


def test_stale_until_first_spat_and_after_timeout(paper_scenario: Scenario) -> None:
    table = table_of(paper_scenario, timeout_s=2.0)
    before = table.state("TL2", None)
    assert before.stale and before.events == [] and before.timestamp is None
    assert set(table.states(None)) == {"TL1", "TL2", "TL3", "TL4"}
    plan = plans(paper_scenario)["TL2"]
    table.accept(
        SpatUpdate(signal_id="TL2", timestamp=100.0, events=only_current(plan, 100.0), plan=plan),
        received_at=100.5,
    )
    assert not table.state("TL2", 100.0).stale
    assert not table.state("TL2", 102.0).stale  # exactly the timeout: still fresh
    assert table.state("TL2", 102.001).stale
    assert table.state("TL2", 102.001).received_at == 100.5
    assert table.state("TL1", 102.0).stale  # never had a SPaT


def test_rejections_keep_the_current_update(paper_scenario: Scenario) -> None:
    table = table_of(paper_scenario)
    plan = plans(paper_scenario)["TL1"]
    good = SpatUpdate(signal_id="TL1", timestamp=50.0, events=only_current(plan, 50.0), plan=plan)
    table.accept(good, received_at=50.0)

    def reason(update: SpatUpdate) -> str:
        with pytest.raises(MessageError) as info:
            table.accept(update, received_at=60.0)
        return info.value.reason

    older = SpatUpdate(signal_id="TL1", timestamp=49.0, events=only_current(plan, 49.0))
    assert reason(older) == "older-than-current"
    same = SpatUpdate(signal_id="TL1", timestamp=50.0, events=only_current(plan, 50.0))
    assert reason(same) == "duplicate"
    unknown = SpatUpdate(signal_id="TL9", timestamp=60.0, events=only_current(plan, 60.0))
    assert reason(unknown) == "unknown-signal"
    expired = SpatUpdate(
        signal_id="TL1",
        timestamp=60.0,
        events=[MovementEvent(state="green", start=0.0, min_end=40.0)],
    )
    assert reason(expired) == "expired"
    assert table.current("TL1") == good


def test_timeout_and_boundaries_are_checked(paper_scenario: Scenario) -> None:
    with pytest.raises(ValueError, match="timeout_s"):
        table_of(paper_scenario, timeout_s=0.0)
    with pytest.raises(ValueError, match="future_boundaries"):
        table_of(paper_scenario, boundaries=2)


phase_st = st.builds(
    PlanPhase,
    state=st.sampled_from(["green", "yellow", "red"]),
    duration_s=st.floats(min_value=1.0, max_value=90.0).map(lambda d: round(d, 1)),
)


@st.composite
def plan_st(draw: st.DrawFn) -> FixedTimePlan:
    phases = draw(st.lists(phase_st, min_size=2, max_size=5))
    if len({p.state for p in phases}) == 1:
        phases[-1] = PlanPhase(
            state="red" if phases[0].state != "red" else "green",
            duration_s=phases[-1].duration_s,
        )
    return FixedTimePlan(
        cycle_s=sum(p.duration_s for p in phases),
        offset_s=draw(st.floats(min_value=-1000.0, max_value=1000.0).map(lambda o: round(o, 3))),
        phases=phases,
    )


def plan_state_at(plan: FixedTimePlan, t: float) -> str:
    u = (t - plan.offset_s) % plan.cycle_s
    acc = 0.0
    for phase in plan.phases:
        acc += phase.duration_s
        if u < acc:
            return phase.state
    return plan.phases[-1].state


@settings(max_examples=150, deadline=None)
@given(
    plan=plan_st(),
    t0=st.floats(min_value=0.0, max_value=1e5),
    dt=st.floats(min_value=0.0, max_value=1e4),
    boundaries=st.integers(min_value=3, max_value=8),
)
def test_extrapolation_invariants(
    plan: FixedTimePlan, t0: float, dt: float, boundaries: int
) -> None:
    """From only the current phase at t0, at any later now: ordered events, the first
    covering now, at least `boundaries` future ends, and each phase's colour is the plan's."""
    now = t0 + dt
    out = events_at(only_current(plan, t0), plan, now, boundaries)
    assert sum(1 for e in out if e.end is not None and e.end > now) >= boundaries
    assert out[0].start is not None and out[0].end is not None
    assert out[0].start <= now + 1e-6 and now < out[0].end
    for prev, cur in itertools.pairwise(out):
        assert prev.end == pytest.approx(cur.start, abs=1e-6)
        assert prev.state != cur.state
    for e in out:
        assert e.start is not None and e.end is not None
        if e.end - max(e.start, now) > 1e-6:  # skip a phase ending within rounding of now
            mid = 0.5 * (max(e.start, now) + e.end)
            assert plan_state_at(plan, mid) == e.state


@st.composite
def given_events_st(draw: st.DrawFn) -> list[MovementEvent]:
    t = draw(st.floats(min_value=-100.0, max_value=100.0).map(lambda x: round(x, 2)))
    events = []
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        d = draw(st.floats(min_value=0.5, max_value=60.0).map(lambda x: round(x, 2)))
        state = draw(st.sampled_from(["green", "yellow", "red", "unknown"]))
        events.append(MovementEvent(state=state, start=t, min_end=t + d, likely_end=t + d))
        t += d
    return events


@settings(max_examples=150, deadline=None)
@given(
    events=given_events_st(),
    plan=plan_st(),
    now=st.floats(min_value=-50.0, max_value=500.0),
    boundaries=st.integers(min_value=3, max_value=8),
)
def test_any_events_with_a_plan_give_a_valid_state(
    events: list[MovementEvent], plan: FixedTimePlan, now: float, boundaries: int
) -> None:
    """Events that do not agree with the plan still give ordered events (the SignalState
    model checks the order) with enough future boundaries, nothing ended before now."""
    table = SpatTable([SignalSite("X", "r", 10.0)], timeout_s=1e9, future_boundaries=boundaries)
    table.accept(SpatUpdate(signal_id="X", timestamp=-200.0, events=events, plan=plan), -200.0)
    out = table.state("X", now).events
    assert sum(1 for e in out if e.end is not None and e.end > now) >= boundaries
    assert all(e.end is None or e.end > now for e in out)
    kept = [e for e in events if e.end is not None and e.end > now]
    assert out[: max(0, len(kept) - 1)] == kept[:-1]  # given events lead (the last may merge)
