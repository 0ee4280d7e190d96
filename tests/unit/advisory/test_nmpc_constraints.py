"""State constraints of the optimal MTLA (flow charts FlowChart_SC_1..4, eq. constr_inter).

Hand cases for every branch: Red Check (shift at/after the horizon, inside it), Green Check
(shift after the horizon; inside it and passed, not passed, passed in the second green),
stale signals, yellow, second shifts, the intersection of two lights, the empty intersection,
which lights count, and every relaxation of an infeasible decision. Horizon 6 s, 60 nodes.
"""

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.advisory.nmpc_constraints import (
    RELAX_M,
    ConstraintParams,
    green_windows,
    light_constraints,
    position_bounds,
    reach_of,
)
from services.advisory.nmpc_reach import Limits, go_witness, project_accel, stop_witness
from services.contract.models import MovementEvent, SignalState

P = ConstraintParams()  # 6 s, 0.1 s, two lights, margin 1.5 s
T = np.round(np.arange(61) * 0.1, 10)
LIM = Limits(j_min=-2.0, j_max=2.0, a_lo=-6.0, a_hi=2.5)
INF = np.inf


def signal(
    sid: str, s_m: float, phases: list[tuple[str, float | None, float | None]], stale: bool = False
) -> SignalState:
    """A signal whose events are (state, start, end) with exact ends."""
    events = [
        MovementEvent(state=c, start=a, min_end=b, max_end=b, likely_end=b)  # type: ignore[arg-type]
        for c, a, b in phases
    ]
    return SignalState(
        signal_id=sid,
        road_id="r",
        s_m=s_m,
        timestamp=0.0,
        received_at=0.0,
        stale=stale,
        events=events,
    )


@dataclass(frozen=True)
class Pass:
    signal_id: str
    window: tuple[float, float]
    green_index: int = 1


@dataclass(frozen=True)
class Plan:
    n_green: int
    targets: tuple[Pass, ...]


def nodes(mask: np.ndarray) -> list[int]:
    return [int(k) for k in np.flatnonzero(mask)]


# --- Red Check (FlowChart_SC_3) ---------------------------------------------------------------


def test_red_shift_after_the_horizon_keeps_the_vehicle_before_the_line_throughout() -> None:
    red = signal("A", 50.0, [("red", -5.0, 10.0), ("green", 10.0, 40.0)])
    b = position_bounds([red], None, 0.0, 0.0)
    (rule,) = b.lights
    assert (rule.check, rule.rule) == ("red", "before")
    assert rule.t_shift_s == pytest.approx(11.5)  # green start + margin
    assert np.all(b.s_max[1:] == 50.0) and b.s_max[0] == INF
    assert np.all(b.s_min == -INF)


def test_red_shift_exactly_at_the_horizon_end_counts_as_after_it() -> None:
    red = signal("A", 50.0, [("red", -5.0, 4.5), ("green", 4.5, 40.0)])  # opens at 6.0
    (rule,) = position_bounds([red], None, 0.0, 0.0).lights
    assert rule.rule == "before"


def test_red_shift_inside_the_horizon_frees_the_line_only_after_the_shift() -> None:
    red = signal("A", 50.0, [("red", -5.0, 3.0), ("green", 3.0, 40.0)])  # opens at 4.5
    b = position_bounds([red], None, 0.0, 0.0)
    assert b.lights[0].rule == "before-until"
    # bounded while the interval before a node still overlaps the red: t_k < 4.5 + dt
    assert nodes(b.s_max == 50.0) == list(range(1, 46))
    assert np.all(b.s_max[46:] == INF) and np.all(b.s_min == -INF)


def test_yellow_and_dark_count_as_red() -> None:
    lit = signal("A", 50.0, [("yellow", -1.0, 2.0), ("red", 2.0, 3.0), ("green", 3.0, 40.0)])
    dark = signal("A", 50.0, [("dark", -1.0, 3.0), ("green", 3.0, 40.0)])
    for sig in (lit, dark):
        b = position_bounds([sig], None, 0.0, 0.0)
        assert b.lights[0].check == "red" and b.lights[0].rule == "before-until"
        assert b.lights[0].t_shift_s == pytest.approx(4.5)


def test_a_stale_signal_or_one_without_events_is_red_for_the_whole_horizon() -> None:
    stale = signal("A", 50.0, [("green", -5.0, 40.0)], stale=True)
    empty = signal("B", 80.0, [])
    b = position_bounds([stale, empty], None, 0.0, 0.0)
    assert [(r.check, r.rule) for r in b.lights] == [("stale", "before"), ("stale", "before")]
    assert np.all(b.s_max[1:] == 50.0)


# --- Green Check (FlowChart_SC_4) -------------------------------------------------------------


def test_green_shift_after_the_horizon_leaves_the_vehicle_free() -> None:
    green = signal("A", 50.0, [("green", -5.0, 20.0), ("red", 20.0, 60.0)])
    b = position_bounds([green], None, 0.0, 0.0)
    assert (b.lights[0].check, b.lights[0].rule) == ("green", "free")
    assert np.all(b.s_max == INF) and np.all(b.s_min == -INF)


def test_green_passed_in_the_current_green_must_be_beyond_after_the_shift() -> None:
    green = signal("A", 50.0, [("green", -5.0, 5.0), ("red", 5.0, 45.0)])  # closes at 3.5
    plan = Plan(1, (Pass("A", (0.0, 3.5)),))
    b = position_bounds([green], plan, 0.0, 0.0)
    assert b.lights[0].rule == "beyond-after"
    # beyond at the last node at or before the shift already: t_k > 3.5 - dt
    assert nodes(b.s_min == 50.0) == list(range(35, 61))
    assert np.all(b.s_max == INF)


def test_green_not_passable_n_green_below_i_must_stay_before_after_the_shift() -> None:
    green = signal("A", 50.0, [("green", -5.0, 5.0), ("red", 5.0, 45.0)])
    for plan in (None, Plan(0, (Pass("A", (0.0, 3.5)),))):
        b = position_bounds([green], plan, 0.0, 0.0)
        assert b.lights[0].rule == "before-after"
        assert nodes(b.s_max == 50.0) == list(range(35, 61))
        assert np.all(b.s_min == -INF)


def test_green_passed_in_the_second_green_n_pass_above_1_stays_before() -> None:
    green = signal("A", 50.0, [("green", -5.0, 5.0), ("red", 5.0, 30.0), ("green", 30.0, 60.0)])
    plan = Plan(1, (Pass("A", (31.5, 58.5), green_index=2),))
    b = position_bounds([green], plan, 0.0, 0.0)
    assert b.lights[0].rule == "before-after"


def test_green_shift_exactly_at_the_horizon_end_is_analysed() -> None:
    green = signal("A", 50.0, [("green", -5.0, 7.5), ("red", 7.5, 45.0)])  # closes at 6.0
    b = position_bounds([green], None, 0.0, 0.0)
    assert b.lights[0].rule == "before-after"
    assert nodes(b.s_max == 50.0) == [60]


def test_the_target_window_is_matched_by_overlap_even_when_clipped_to_now() -> None:
    green = signal("A", 50.0, [("green", -30.0, 5.0), ("red", 5.0, 45.0)])
    plan = Plan(1, (Pass("A", (0.0, 3.5)),))  # the MTLA clips the window's start to t
    assert position_bounds([green], plan, 0.0, 0.0).lights[0].rule == "beyond-after"


# --- Second shifts, margins, uncertain timing -------------------------------------------------


def test_red_with_a_short_green_inside_the_horizon() -> None:
    sig = signal("A", 50.0, [("red", -5.0, 1.0), ("green", 1.0, 4.5), ("red", 4.5, 40.0)])
    passed = position_bounds([sig], Plan(1, (Pass("A", (2.5, 3.0)),)), 0.0, 0.0)
    rule = passed.lights[0]
    assert rule.rule == "window"
    assert nodes(passed.s_max == 50.0) == list(range(1, 26))  # t_k < 2.5 + dt
    assert nodes(passed.s_min == 50.0) == list(range(30, 61))  # t_k > 3.0 - dt
    skipped = position_bounds([sig], None, 0.0, 0.0)
    assert skipped.lights[0].rule == "before" and np.all(skipped.s_max[1:] == 50.0)


def test_green_then_a_short_red_frees_the_line_after_the_next_opening() -> None:
    sig = signal("A", 50.0, [("green", -5.0, 2.0), ("red", 2.0, 4.0), ("green", 4.0, 40.0)])
    b = position_bounds([sig], None, 0.0, 0.0)
    rule = b.lights[0]
    assert rule.rule == "before-after"
    assert (rule.before_from_s, rule.before_until_s) == pytest.approx((0.5, 5.5))
    assert nodes(b.s_max == 50.0) == list(range(5, 56))


def test_a_green_shorter_than_twice_the_margin_is_no_window() -> None:
    sig = signal("A", 50.0, [("red", -5.0, 1.0), ("green", 1.0, 3.5), ("red", 3.5, 40.0)])
    assert green_windows(sig, 1.5) == ()
    assert position_bounds([sig], None, 0.0, 0.0).lights[0].rule == "before"


def test_the_margin_is_configurable_and_zero_means_the_raw_phases() -> None:
    sig = signal("A", 50.0, [("red", -5.0, 3.0), ("green", 3.0, 40.0)])
    b = position_bounds([sig], None, 0.0, 0.0, params=ConstraintParams(time_margin_s=0.0))
    assert b.lights[0].t_shift_s == pytest.approx(3.0)


def test_uncertain_timing_uses_the_latest_red_end_and_the_earliest_green_end() -> None:
    events = [
        MovementEvent(state="red", start=-5.0, min_end=2.0, max_end=3.0, likely_end=2.5),
        MovementEvent(state="green", start=3.0, min_end=20.0, max_end=25.0, likely_end=22.0),
    ]
    sig = SignalState(
        signal_id="A",
        road_id="r",
        s_m=50.0,
        timestamp=0.0,
        received_at=0.0,
        stale=False,
        events=events,
    )
    assert green_windows(sig, 1.5) == ((4.5, 18.5),)


# --- Which lights, eq. constr_inter -----------------------------------------------------------


def test_only_the_first_two_stop_lines_at_or_ahead_of_the_front_count() -> None:
    sigs = [signal(sid, s, [("red", -5.0, 40.0)]) for sid, s in [("B", 30), ("A", 10), ("C", 60)]]
    behind = signal("Z", 5.0, [("red", -5.0, 40.0)])
    rules = light_constraints([*sigs, behind], None, 10.0, 0.0)
    assert [(r.signal_id, r.index) for r in rules] == [("A", 1), ("B", 2)]


def test_two_lights_are_intersected_node_by_node() -> None:
    first = signal("A", 30.0, [("green", -5.0, 4.0), ("red", 4.0, 40.0)])  # closes at 2.5
    second = signal("B", 90.0, [("red", -5.0, 40.0)])
    plan = Plan(1, (Pass("A", (0.0, 2.5)),))
    b = position_bounds([second, first], plan, 0.0, 0.0)
    assert [r.rule for r in b.lights] == ["beyond-after", "before"]
    assert np.all(b.s_max[1:] == 90.0)
    assert nodes(b.s_min == 30.0) == list(range(25, 61))
    assert np.all(b.s_min[:25] == -INF)


def test_an_empty_intersection_lets_the_upper_bound_win() -> None:
    near = signal("A", 30.0, [("red", -5.0, 40.0)])
    far = signal("B", 40.0, [("green", -5.0, 3.0), ("red", 3.0, 40.0)])  # closes at 1.5
    plan = Plan(1, (Pass("B", (0.0, 1.5)),))  # inconsistent on purpose: B passed, A not
    b = position_bounds([near, far], plan, 0.0, 0.0)
    assert np.all(b.s_max[1:] == 30.0)
    assert np.all(b.s_min == -INF)


# --- Relaxation of infeasible decisions (module doc) -----------------------------------------


def bounds_from(state: tuple[float, float], sigs: list[SignalState], plan: Plan | None = None):
    a0 = project_accel(state[1], state[0], LIM, 0.1)
    return position_bounds(sigs, plan, 0.0, 0.0, state=(state[0], a0), limits=LIM)


def test_a_pass_that_cannot_be_reached_becomes_a_stop() -> None:
    green = signal("A", 100.0, [("green", -5.0, 4.0), ("red", 4.0, 40.0)])  # closes at 2.5
    b = bounds_from((2.0, 0.0), [green], Plan(1, (Pass("A", (0.0, 2.5)),)))
    rule = b.lights[0]
    assert (rule.rule, rule.relaxed) == ("before-after", "cannot-reach")
    assert np.all(b.s_min == -INF) and not b.relaxed


def test_a_pass_reachable_only_by_the_raw_end_of_green_is_a_late_pass() -> None:
    green = signal("A", 40.0, [("green", -5.0, 3.5), ("red", 3.5, 40.0)])  # closes at 2.0
    b = bounds_from((14.0, 0.0), [green], Plan(1, (Pass("A", (0.0, 2.0)),)))
    # at full acceleration from 14 m/s: about 31 m by 2.0 s, 57 m by 3.5 s (the raw end)
    rule = b.lights[0]
    assert (rule.rule, rule.relaxed, rule.beyond_from_s) == ("beyond-after", "late-pass", 3.5)


def test_a_vehicle_that_cannot_stop_for_a_changing_light_passes_if_it_can() -> None:
    green = signal("A", 10.0, [("green", -5.0, 3.0), ("red", 3.0, 40.0)])  # closes at 1.5
    b = bounds_from((14.0, 0.0), [green])  # no MTLA plan: the flow chart says stop
    rule = b.lights[0]
    assert (rule.rule, rule.relaxed) == ("beyond-after", "cannot-stop")


def test_a_red_that_cannot_be_respected_is_moved_to_the_fastest_stop() -> None:
    red = signal("A", 20.0, [("red", -5.0, 40.0)])
    b = bounds_from((14.0, 0.0), [red])
    assert b.lights[0].relaxed == "cannot-stop" and b.relaxed
    stop = stop_witness(14.0, 0.0, LIM, 0.1, 60)
    assert stop is not None
    assert np.all(stop.s[1:] <= b.s_max[1:] + 1e-9)  # the witness meets the relaxed bound
    assert np.max(b.s_max[1:]) == pytest.approx(np.max(stop.s) + RELAX_M)
    assert np.all(b.s_max[1:] >= 20.0)  # never tighter than the line


def test_a_dilemma_keeps_the_decision_and_relaxes_the_bound() -> None:
    green = signal("A", 30.0, [("green", -5.0, 1.6), ("red", 1.6, 40.0)])  # closes at 0.1
    b = bounds_from((14.0, 0.0), [green])
    assert b.lights[0].relaxed == "dilemma" and b.relaxed


def test_far_lights_need_no_witness() -> None:
    red = signal("A", 500.0, [("red", -5.0, 40.0)])
    b = bounds_from((14.0, 0.0), [red])
    assert b.lights[0].relaxed is None and not b.relaxed
    assert np.all(b.s_max[1:] == 500.0)


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="multiple"):
        ConstraintParams(horizon_s=6.05)
    with pytest.raises(ValueError, match="max_lights"):
        ConstraintParams(max_lights=0)
    with pytest.raises(ValueError, match="time_margin_s"):
        ConstraintParams(time_margin_s=-1.0)


# --- Properties -------------------------------------------------------------------------------

phase = st.tuples(st.sampled_from(["green", "red", "yellow"]), st.floats(0.3, 20.0))


@st.composite
def signals(draw: st.DrawFn) -> list[SignalState]:
    out = []
    for k in range(draw(st.integers(1, 3))):
        start = -draw(st.floats(0.0, 20.0))
        phases = []
        for colour, dur in draw(st.lists(phase, min_size=1, max_size=5)):
            phases.append((colour, start, start + dur))
            start += dur
        out.append(signal(f"S{k}", draw(st.floats(0.0, 200.0)), phases))
    return out


@settings(max_examples=150, deadline=None)
@given(
    sigs=signals(),
    v0=st.floats(0.0, 20.0),
    a0=st.floats(-6.0, 2.5),
    passes=st.booleans(),
)
def test_bounds_are_consistent_and_a_stop_meets_every_upper_bound(
    sigs: list[SignalState], v0: float, a0: float, passes: bool
) -> None:
    """s_min <= s_max everywhere, node 0 unbounded, bounds are stop lines (or moved to a
    witness), and with only upper bounds the fastest stop meets them all (the OCP is feasible),
    with only lower bounds the fastest progress does."""
    a0 = project_accel(a0, v0, LIM, 0.1)
    plan = Plan(len(sigs), tuple(Pass(s.signal_id, (0.0, 1e4)) for s in sigs)) if passes else None
    b = position_bounds(sigs, plan, 0.0, 0.0, state=(v0, a0), limits=LIM)
    assert np.all(b.s_min <= b.s_max)
    assert b.s_min[0] == -INF and b.s_max[0] == INF
    plain = position_bounds(sigs, plan, 0.0, 0.0)
    lines = {s.s_m for s in sigs} | {INF, -INF}
    assert set(plain.s_max) <= lines and set(plain.s_min) <= lines
    if not b.relaxed:
        assert set(b.s_max) <= lines and set(b.s_min) <= lines
    reach = reach_of(0.0, v0, a0, LIM, P)
    assert reach is not None
    if np.all(b.s_min == -INF):
        assert np.all(reach.s_lo <= b.s_max + 1e-9)
    go = go_witness(v0, a0, LIM, 0.1, 60)
    if np.all(b.s_max == INF):
        assert np.all(go.s >= b.s_min - 1e-9)
