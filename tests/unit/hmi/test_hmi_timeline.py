"""The phase timeline kept for the time–space diagram (`hmi.timeline`)."""

import itertools

from hypothesis import given
from hypothesis import strategies as st

from hmi.timeline import Phase, merge_timeline, next_switch, phase_at, phases_from_events
from services.common.signal_timing import plan_events
from services.contract import FixedTimePlan, MovementEvent, PlanPhase

PLAN = FixedTimePlan(
    cycle_s=75.0,
    offset_s=0.0,
    phases=[PlanPhase(state="green", duration_s=40.0), PlanPhase(state="red", duration_s=35.0)],
)


def _ordered(phases: list[Phase]) -> bool:
    return all(a.end is not None and a.end <= b.start + 1e-6 for a, b in itertools.pairwise(phases))


def test_phases_from_plan_events_are_contiguous() -> None:
    phases = phases_from_events(plan_events(PLAN, 10.0), 10.0)
    assert phases[0] == Phase("green", 0.0, 40.0)
    assert phases[1] == Phase("red", 40.0, 75.0)
    assert _ordered(phases)


def test_missing_start_uses_now_then_previous_end() -> None:
    events = [
        MovementEvent(state="red", min_end=20.0),
        MovementEvent(state="green", min_end=50.0),
    ]
    assert phases_from_events(events, 5.0) == [Phase("red", 5.0, 20.0), Phase("green", 20.0, 50.0)]


def test_open_ended_phase_stops_the_list() -> None:
    events = [MovementEvent(state="dark", min_end=None), MovementEvent(state="red", min_end=9.0)]
    assert phases_from_events(events, 1.0) == [Phase("dark", 1.0, None)]


def test_merge_keeps_the_past_and_takes_the_new_future() -> None:
    t1 = merge_timeline([], plan_events(PLAN, 10.0), 10.0, -1e9)
    t2 = merge_timeline(t1, plan_events(PLAN, 80.0), 80.0, -1e9)
    # The green 0-40 and red 40-75 seen at t=10 stay; the new message starts at 75.
    assert t2[0] == Phase("green", 0.0, 40.0)
    assert t2[1] == Phase("red", 40.0, 75.0)
    assert t2[2].start == 75.0 and t2[2].state == "green"
    assert _ordered(t2)


def test_same_colour_continues_the_kept_phase() -> None:
    first = [MovementEvent(state="red", start=0.0, min_end=10.0)]
    again = [MovementEvent(state="red", start=10.0, min_end=30.0)]
    merged = merge_timeline(merge_timeline([], first, 0.0, -1e9), again, 10.0, -1e9)
    assert merged == [Phase("red", 0.0, 30.0)]


def test_old_phases_are_dropped() -> None:
    t1 = merge_timeline([], plan_events(PLAN, 10.0), 10.0, -1e9)
    t2 = merge_timeline(t1, plan_events(PLAN, 300.0), 300.0, keep_from=200.0)
    assert all(p.end is None or p.end >= 200.0 for p in t2)


def test_next_switch_and_phase_at() -> None:
    events = plan_events(PLAN, 10.0)
    assert next_switch(events, 10.0) == ("green", 40.0)
    assert next_switch(events, 45.0) == ("red", 75.0)
    assert next_switch([MovementEvent(state="red", start=0.0, min_end=5.0)], 6.0) == (None, None)
    assert phase_at(phases_from_events(events, 10.0), 41.0) == Phase("red", 40.0, 75.0)
    assert phase_at([], 0.0) is None


@st.composite
def _messages(draw: st.DrawFn) -> list[tuple[float, list[MovementEvent]]]:
    """A sequence of (t_now, events) with arbitrary but valid, ordered events."""
    out = []
    t = draw(st.floats(0, 100))
    for _ in range(draw(st.integers(1, 6))):
        t += draw(st.floats(0, 50))
        start = t - draw(st.floats(0, 30))
        events = []
        for _ in range(draw(st.integers(1, 5))):
            end = start + draw(st.floats(0.5, 40))
            events.append(
                MovementEvent(
                    state=draw(st.sampled_from(["green", "red", "yellow"])),
                    start=start,
                    min_end=end,
                    max_end=end,
                    likely_end=end,
                )
            )
            start = end
        out.append((t, events))
    return out


@given(_messages(), st.floats(0, 200))
def test_merged_timeline_is_ordered_bounded_and_ends_with_the_newest(
    messages: list[tuple[float, list[MovementEvent]]], keep_back: float
) -> None:
    timeline: list[Phase] = []
    for t, events in messages:
        timeline = merge_timeline(timeline, events, t, t - keep_back)
        assert _ordered(timeline)
        assert all(p.end is None or p.end >= t - keep_back for p in timeline)
        new = [p for p in phases_from_events(events, t) if p.end is None or p.end >= t - keep_back]
        if not new:
            continue
        tail = timeline[-len(new) :]
        # The newest message wins from its first phase on (which may continue a kept phase
        # of the same colour, so only its start may be earlier).
        assert [(p.state, p.end) for p in tail] == [(p.state, p.end) for p in new]
        assert [p.start for p in tail[1:]] == [p.start for p in new[1:]]
        assert tail[0].start <= new[0].start
        assert all(
            p.end is not None and p.end <= new[0].start + 1e-6 for p in timeline[: -len(new)]
        )
