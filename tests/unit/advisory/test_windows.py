"""Green windows from `SignalState.events` (input of the Green Check / Red Check)."""

import math

from services.advisory.windows import compile_timing, windows_at
from services.common.signal_timing import signal_state_from_plan
from services.contract import MovementEvent, SignalState

M = 1.5  # margin, s
CAP = 3600.0


def _state(events: list[MovementEvent], stale: bool = False) -> SignalState:
    return SignalState(
        signal_id="TL1",
        road_id="corridor",
        s_m=300.0,
        timestamp=0.0,
        received_at=0.0,
        stale=stale,
        events=events,
    )


def test_green_now_gives_current_and_next_green(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(75.0, 0.0, [("green", 40.0), ("red", 35.0)])
    timing = compile_timing(signal_state_from_plan("TL1", "corridor", 300.0, plan, 0.0))
    wa = windows_at(timing, 10.0, 2, M, CAP)
    assert wa.known and wa.green_now
    assert wa.current_green_end == 40.0
    # j = 1: the current green [0, 40) shrunk to [1.5, 38.5], clipped to now (10 s);
    # j = 2: the next green [75, 115) shrunk to [76.5, 113.5].
    assert wa.windows == ((1, 10.0, 38.5), (2, 76.5, 113.5))


def test_red_now_gives_only_the_first_green(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(75.0, 0.0, [("green", 40.0), ("red", 35.0)])
    timing = compile_timing(signal_state_from_plan("TL1", "corridor", 300.0, plan, 50.0))
    wa = windows_at(timing, 50.0, 2, M, CAP)
    assert wa.known and not wa.green_now and math.isnan(wa.current_green_end)
    assert wa.windows == ((1, 76.5, 113.5),)
    assert windows_at(timing, 50.0, 3, M, CAP).windows[1] == (2, 151.5, 188.5)


def test_yellow_is_not_green(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(75.0, 0.0, [("green", 30.0), ("yellow", 5.0), ("red", 40.0)])
    timing = compile_timing(signal_state_from_plan("TL1", "corridor", 300.0, plan, 0.0))
    assert timing.greens[0] == (0.0, 30.0)
    assert windows_at(timing, 1.0, 2, M, CAP).windows[0] == (1, 1.5, 28.5)


def test_uncertain_timing_keeps_only_the_certainly_green_part() -> None:
    events = [
        MovementEvent(state="red", start=-10.0, min_end=10.0, max_end=14.0, likely_end=12.0),
        MovementEvent(state="green", start=12.0, min_end=30.0, max_end=36.0, likely_end=33.0),
        MovementEvent(state="red", start=33.0, min_end=None),
    ]
    timing = compile_timing(_state(events))
    # green from the red's latest end (14) to the green's earliest end (30)
    assert timing.greens == ((14.0, 30.0),)
    assert timing.known_until == math.inf
    assert windows_at(timing, 0.0, 2, M, CAP).windows == ((1, 15.5, 28.5),)


def test_stale_missing_dark_and_expired_are_unknown(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(75.0, 0.0, [("green", 40.0), ("red", 35.0)])
    fresh = signal_state_from_plan("TL1", "corridor", 300.0, plan, 0.0)
    stale = fresh.model_copy(update={"stale": True})
    assert not windows_at(compile_timing(stale), 0.0, 2, M, CAP).known
    assert not windows_at(compile_timing(_state([])), 0.0, 2, M, CAP).known
    timing = compile_timing(fresh)
    assert not windows_at(timing, timing.known_until + 1.0, 2, M, CAP).known
    dark = [
        MovementEvent(state="dark", start=-5.0, min_end=20.0),
        MovementEvent(state="green", start=20.0, min_end=60.0),
    ]
    assert not windows_at(compile_timing(_state(dark)), 0.0, 2, M, CAP).known
    # after the dark phase the green is usable again
    assert windows_at(compile_timing(_state(dark)), 21.0, 2, M, CAP).windows == ((1, 21.5, 58.5),)


def test_greens_after_a_future_unknown_phase_are_not_used() -> None:
    events = [
        MovementEvent(state="green", start=-5.0, min_end=20.0),
        MovementEvent(state="unknown", start=20.0, min_end=30.0),
        MovementEvent(state="green", start=30.0, min_end=60.0),
    ]
    wa = windows_at(compile_timing(_state(events)), 0.0, 2, M, CAP)
    assert wa.known and wa.green_now
    assert wa.windows == ((1, 0.0, 18.5),)


def test_adjacent_greens_merge_and_open_green_is_capped() -> None:
    events = [
        MovementEvent(state="green", start=-5.0, min_end=10.0),
        MovementEvent(state="green", start=10.0, min_end=None),
    ]
    timing = compile_timing(_state(events))
    assert timing.greens == ((-5.0, math.inf),)
    wa = windows_at(timing, 100.0, 2, M, CAP)
    assert wa.windows == ((1, 100.0, 100.0 + CAP),)


def test_green_shorter_than_two_margins_keeps_its_index(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(60.0, 0.0, [("green", 2.0), ("red", 58.0)])
    timing = compile_timing(signal_state_from_plan("TL1", "corridor", 300.0, plan, 0.5))
    (j, t0, t1), second = windows_at(timing, 0.5, 2, M, CAP).windows
    assert j == 1 and t1 <= t0  # empty, so infeasible
    assert second == (2, 61.5, 60.5)
