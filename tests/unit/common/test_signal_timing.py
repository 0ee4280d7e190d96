"""Fixed-time plans as MovementEvents (services.common.signal_timing): the paper's four lights
against a hand computation, merging across the cycle start, and hypothesis invariants."""

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.common.signal_timing import (
    DEFAULT_FUTURE_BOUNDARIES,
    plan_events,
    signal_state_from_plan,
    spat_from_plan,
)
from services.contract import FixedTimePlan, MovementEvent, SignalState, SpatUpdate
from services.contract.scenario import Scenario

G, R, Y = "green", "red", "yellow"

# Hand computation for the paper's lights (cycle 75 s; phase list from offset + k * 75):
#   TL1 offset  0: green 40, red 35  -> green [0, 40),  red [40, 75)
#   TL2 offset 18: green 35, red 40  -> green [18, 53), red [53, 93) = [-22, 18) a cycle earlier
#   TL3 offset  5: green 35, red 40  -> green [5, 40),  red [40, 80) = [-35, 5)
#   TL4 offset 50: green 40, red 35  -> green [50, 90) = [-25, 15), red [15, 50)
# (signal, t) -> the first six events (state, start, end).
HAND: dict[tuple[str, float], list[tuple[str, float, float]]] = {
    ("TL1", 0.0): [
        (G, 0, 40),
        (R, 40, 75),
        (G, 75, 115),
        (R, 115, 150),
        (G, 150, 190),
        (R, 190, 225),
    ],
    ("TL1", 17.9): [
        (G, 0, 40),
        (R, 40, 75),
        (G, 75, 115),
        (R, 115, 150),
        (G, 150, 190),
        (R, 190, 225),
    ],
    ("TL1", 40.0): [
        (R, 40, 75),
        (G, 75, 115),
        (R, 115, 150),
        (G, 150, 190),
        (R, 190, 225),
        (G, 225, 265),
    ],
    ("TL1", 74.99): [
        (R, 40, 75),
        (G, 75, 115),
        (R, 115, 150),
        (G, 150, 190),
        (R, 190, 225),
        (G, 225, 265),
    ],
    ("TL1", 150.0): [
        (G, 150, 190),
        (R, 190, 225),
        (G, 225, 265),
        (R, 265, 300),
        (G, 300, 340),
        (R, 340, 375),
    ],
    ("TL2", 0.0): [
        (R, -22, 18),
        (G, 18, 53),
        (R, 53, 93),
        (G, 93, 128),
        (R, 128, 168),
        (G, 168, 203),
    ],
    ("TL2", 17.9): [
        (R, -22, 18),
        (G, 18, 53),
        (R, 53, 93),
        (G, 93, 128),
        (R, 128, 168),
        (G, 168, 203),
    ],
    ("TL2", 18.0): [
        (G, 18, 53),
        (R, 53, 93),
        (G, 93, 128),
        (R, 128, 168),
        (G, 168, 203),
        (R, 203, 243),
    ],
    ("TL2", 74.99): [
        (R, 53, 93),
        (G, 93, 128),
        (R, 128, 168),
        (G, 168, 203),
        (R, 203, 243),
        (G, 243, 278),
    ],
    ("TL2", 150.0): [
        (R, 128, 168),
        (G, 168, 203),
        (R, 203, 243),
        (G, 243, 278),
        (R, 278, 318),
        (G, 318, 353),
    ],
    ("TL3", 0.0): [
        (R, -35, 5),
        (G, 5, 40),
        (R, 40, 80),
        (G, 80, 115),
        (R, 115, 155),
        (G, 155, 190),
    ],
    ("TL3", 17.9): [
        (G, 5, 40),
        (R, 40, 80),
        (G, 80, 115),
        (R, 115, 155),
        (G, 155, 190),
        (R, 190, 230),
    ],
    ("TL3", 18.0): [
        (G, 5, 40),
        (R, 40, 80),
        (G, 80, 115),
        (R, 115, 155),
        (G, 155, 190),
        (R, 190, 230),
    ],
    ("TL3", 74.99): [
        (R, 40, 80),
        (G, 80, 115),
        (R, 115, 155),
        (G, 155, 190),
        (R, 190, 230),
        (G, 230, 265),
    ],
    ("TL3", 150.0): [
        (R, 115, 155),
        (G, 155, 190),
        (R, 190, 230),
        (G, 230, 265),
        (R, 265, 305),
        (G, 305, 340),
    ],
    ("TL4", 0.0): [
        (G, -25, 15),
        (R, 15, 50),
        (G, 50, 90),
        (R, 90, 125),
        (G, 125, 165),
        (R, 165, 200),
    ],
    ("TL4", 17.9): [
        (R, 15, 50),
        (G, 50, 90),
        (R, 90, 125),
        (G, 125, 165),
        (R, 165, 200),
        (G, 200, 240),
    ],
    ("TL4", 18.0): [
        (R, 15, 50),
        (G, 50, 90),
        (R, 90, 125),
        (G, 125, 165),
        (R, 165, 200),
        (G, 200, 240),
    ],
    ("TL4", 74.99): [
        (G, 50, 90),
        (R, 90, 125),
        (G, 125, 165),
        (R, 165, 200),
        (G, 200, 240),
        (R, 240, 275),
    ],
    ("TL4", 150.0): [
        (G, 125, 165),
        (R, 165, 200),
        (G, 200, 240),
        (R, 240, 275),
        (G, 275, 315),
        (R, 315, 350),
    ],
}


def _plans(scenario: Scenario) -> dict[str, FixedTimePlan]:
    return {sig.id: sig.plan() for sig in scenario.signals}


def _triples(events: list[MovementEvent]) -> list[tuple[str, float | None, float | None]]:
    return [(e.state, e.start, e.end) for e in events]


@pytest.mark.parametrize(("signal", "t"), sorted(HAND))
def test_paper_lights_against_hand_computation(
    paper_scenario: Scenario, signal: str, t: float
) -> None:
    events = plan_events(_plans(paper_scenario)[signal], t)
    assert len(events) == DEFAULT_FUTURE_BOUNDARIES == 6
    got = _triples(events)
    expected = HAND[(signal, t)]
    assert [g[0] for g in got] == [e[0] for e in expected]
    for (_, start, end), (_, start_x, end_x) in zip(got, expected, strict=True):
        assert start == pytest.approx(start_x, abs=1e-9)
        assert end == pytest.approx(end_x, abs=1e-9)
    for e in events:  # a fixed-time controller knows its ends exactly
        assert e.min_end == e.max_end == e.likely_end
        assert e.confidence is None


def test_at_least_three_future_boundaries_whenever_a_plan_is_known(
    paper_scenario: Scenario,
) -> None:
    for plan in _plans(paper_scenario).values():
        for t in (0.0, 17.9, 18.0, 74.99, 150.0, 1e9):
            events = plan_events(plan, t)
            assert sum(1 for e in events if e.end is not None and e.end > t) >= 3


def test_far_from_the_offset(paper_scenario: Scenario) -> None:
    """At a UNIX-like time, TL2 (offset 18) is where the cycle count puts it."""
    plan = _plans(paper_scenario)["TL2"]
    k = 22_666_666
    t = 18.0 + k * 75.0 + 40.0  # 5 s into the red of cycle k
    first = plan_events(plan, t)[0]
    assert first.state == R
    assert first.start == pytest.approx(18.0 + k * 75.0 + 35.0, abs=1e-6)
    assert first.end == pytest.approx(18.0 + (k + 1) * 75.0, abs=1e-6)


def test_negative_times(paper_scenario: Scenario) -> None:
    plan = _plans(paper_scenario)["TL1"]
    assert _triples(plan_events(plan, -1.0, min_future_boundaries=2)) == [
        (R, -35.0, 0.0),
        (G, 0.0, 40.0),
    ]


# --- merging same-colour phases -------------------------------------------------------------

# A cycle that starts and ends red: red 10, green 30, yellow 5, red 30 (75 s), offset 0.
WRAPPED = FixedTimePlan(
    cycle_s=75.0,
    offset_s=0.0,
    phases=[
        {"state": R, "duration_s": 10.0},
        {"state": G, "duration_s": 30.0},
        {"state": Y, "duration_s": 5.0},
        {"state": R, "duration_s": 30.0},
    ],
)


@pytest.mark.parametrize(
    ("t", "expected"),
    [
        (5.0, [(R, -30, 10), (G, 10, 40), (Y, 40, 45), (R, 45, 85), (G, 85, 115), (Y, 115, 120)]),
        (0.0, [(R, -30, 10), (G, 10, 40), (Y, 40, 45), (R, 45, 85), (G, 85, 115), (Y, 115, 120)]),
        (-1.0, [(R, -30, 10), (G, 10, 40), (Y, 40, 45), (R, 45, 85), (G, 85, 115), (Y, 115, 120)]),
        (
            60.0,
            [(R, 45, 85), (G, 85, 115), (Y, 115, 120), (R, 120, 160), (G, 160, 190), (Y, 190, 195)],
        ),
        (
            75.0,
            [(R, 45, 85), (G, 85, 115), (Y, 115, 120), (R, 120, 160), (G, 160, 190), (Y, 190, 195)],
        ),
        (
            42.0,
            [(Y, 40, 45), (R, 45, 85), (G, 85, 115), (Y, 115, 120), (R, 120, 160), (G, 160, 190)],
        ),
    ],
)
def test_same_colour_phases_merge_across_the_cycle_start(
    t: float, expected: list[tuple[str, float, float]]
) -> None:
    assert _triples(plan_events(WRAPPED, t)) == [(s, float(a), float(b)) for s, a, b in expected]


def test_adjacent_same_colour_phases_inside_a_cycle_merge() -> None:
    plan = FixedTimePlan(
        cycle_s=60.0,
        offset_s=0.0,
        phases=[
            {"state": G, "duration_s": 20.0},
            {"state": G, "duration_s": 10.0},
            {"state": R, "duration_s": 15.0},
            {"state": R, "duration_s": 15.0},
        ],
    )
    assert _triples(plan_events(plan, 25.0, min_future_boundaries=3)) == [
        (G, 0.0, 30.0),
        (R, 30.0, 60.0),
        (G, 60.0, 90.0),
    ]


@pytest.mark.parametrize(
    "phases",
    [
        [{"state": R, "duration_s": 75.0}],
        [{"state": G, "duration_s": 30.0}, {"state": G, "duration_s": 45.0}],
    ],
)
def test_single_colour_plan_is_one_open_event(phases: list[dict[str, object]]) -> None:
    plan = FixedTimePlan(cycle_s=75.0, offset_s=3.0, phases=phases)
    for t in (0.0, 1000.0):
        [event] = plan_events(plan, t, min_future_boundaries=6, until=t + 500.0)
        assert event.state == phases[0]["state"]
        assert event.start is None and event.end is None


# --- how many events ------------------------------------------------------------------------


@pytest.mark.parametrize("n", [0, 1, 2, 3, 6, 11])
def test_min_future_boundaries(paper_scenario: Scenario, n: int) -> None:
    for plan in _plans(paper_scenario).values():
        for t in (0.0, 17.9, 74.99):
            events = plan_events(plan, t, min_future_boundaries=n)
            assert len(events) == max(n, 1)  # the current phase is always listed
            assert all(e.end is not None and e.end > t for e in events)


@pytest.mark.parametrize("horizon", [0.0, 10.0, 39.9, 40.0, 40.1, 500.0])
def test_until(paper_scenario: Scenario, horizon: float) -> None:
    plan = _plans(paper_scenario)["TL1"]
    t = 0.0
    events = plan_events(plan, t, min_future_boundaries=1, until=t + horizon)
    last = events[-1].end
    assert last is not None and last >= t + horizon
    if len(events) > 1:
        before = events[-2].end
        assert before is not None and before < t + horizon  # no more than needed
    # until never shortens the list below min_future_boundaries
    assert len(plan_events(plan, t, min_future_boundaries=6, until=t + horizon)) >= 6


def test_spat_and_signal_state_from_plan(paper_scenario: Scenario) -> None:
    plan = _plans(paper_scenario)["TL3"]
    spat = spat_from_plan("TL3", plan, 17.9)
    assert isinstance(spat, SpatUpdate)
    assert (spat.signal_id, spat.timestamp, spat.plan, spat.source) == (
        "TL3",
        17.9,
        plan,
        "fixed-time",
    )
    assert spat.events == plan_events(plan, 17.9)
    state = signal_state_from_plan("TL3", "corridor", 1000.0, plan, 17.9)
    assert isinstance(state, SignalState)
    assert (state.road_id, state.s_m, state.stale, state.timestamp, state.received_at) == (
        "corridor",
        1000.0,
        False,
        17.9,
        17.9,
    )
    assert state.events == spat.events


# --- hypothesis: invariants for any plan ----------------------------------------------------


@st.composite
def plans(draw: st.DrawFn) -> FixedTimePlan:
    phases = draw(
        st.lists(
            st.fixed_dictionaries(
                {
                    "state": st.sampled_from([G, Y, R]),
                    "duration_s": st.integers(min_value=1, max_value=1200).map(lambda d: d / 10),
                }
            ),
            min_size=2,
            max_size=6,
        ).filter(lambda ps: len({p["state"] for p in ps}) > 1)
    )
    offset = draw(st.integers(min_value=-100_000, max_value=100_000).map(lambda o: o / 10))
    return FixedTimePlan(
        cycle_s=sum(p["duration_s"] for p in phases), offset_s=offset, phases=phases
    )


def _colour_at(plan: FixedTimePlan, t: float) -> str:
    """Reference: the plan's colour at time t, walking the phase list from the cycle start."""
    u = (t - plan.offset_s) % plan.cycle_s
    for phase in plan.phases:
        if u < phase.duration_s:
            return phase.state
        u -= phase.duration_s
    return plan.phases[-1].state


TIMING = settings(max_examples=200, deadline=None)
times = st.floats(min_value=-1e6, max_value=1e6)


@TIMING
@given(plan=plans(), t=times, n=st.integers(min_value=0, max_value=10))
def test_events_are_contiguous_alternating_and_start_with_the_current_phase(
    plan: FixedTimePlan, t: float, n: int
) -> None:
    events = plan_events(plan, t, min_future_boundaries=n)
    assert len(events) == max(n, 1)
    first = events[0]
    assert first.start is not None and first.end is not None
    assert first.start - 1e-6 <= t < first.end + 1e-6
    for a, b in itertools.pairwise(events):
        assert a.end == b.start  # contiguous
        assert a.state != b.state  # same colours were merged
    for e in events:
        assert e.start is not None and e.end is not None
        assert 0.0 < e.end - e.start < plan.cycle_s + 1e-6
        assert e.min_end == e.max_end == e.likely_end
    SpatUpdate(signal_id="x", timestamp=t, events=events, plan=plan)  # the contract accepts it


@TIMING
@given(plan=plans(), t=times, data=st.data())
def test_event_colours_are_the_plan_colours(
    plan: FixedTimePlan, t: float, data: st.DataObject
) -> None:
    events = plan_events(plan, t)
    for e in events:
        assert e.start is not None and e.end is not None
        if e.end - e.start < 2e-3:
            continue
        inside = data.draw(st.floats(min_value=e.start + 1e-3, max_value=e.end - 1e-3))
        assert _colour_at(plan, inside) == e.state


@TIMING
@given(
    plan=plans(),
    t=st.integers(min_value=-10_000_000, max_value=10_000_000).map(lambda m: m / 10 + 0.05),
    k=st.integers(min_value=-3, max_value=3),
)
def test_events_repeat_every_cycle(plan: FixedTimePlan, t: float, k: int) -> None:
    """Shifting t by whole cycles shifts the events by as much (t is kept 50 ms away from the
    boundaries, which lie on tenths of a second, so rounding cannot move t across one)."""
    base = plan_events(plan, t)
    shifted = plan_events(plan, t + k * plan.cycle_s)
    assert [e.state for e in shifted] == [e.state for e in base]
    for a, b in zip(base, shifted, strict=True):
        assert a.start is not None and b.start is not None
        assert b.start - a.start == pytest.approx(k * plan.cycle_s, abs=1e-6)


@TIMING
@given(plan=plans(), t=times, horizon=st.floats(min_value=0.0, max_value=2000.0))
def test_until_covers_the_horizon(plan: FixedTimePlan, t: float, horizon: float) -> None:
    events = plan_events(plan, t, min_future_boundaries=3, until=t + horizon)
    assert len(events) >= 3
    last = events[-1].end
    assert last is not None and last >= t + horizon
    assert math.isfinite(last)
