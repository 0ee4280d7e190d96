"""Fixed-time controllers: colours agree with the shared timing module, merged phases, SPaT and
the cached SignalState."""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.common.signal_timing import plan_events
from services.contract.models import PlanPhase, SpatUpdate
from services.contract.scenario import SignalSpec
from simulator.signals import FixedTimeController

SPEC = SignalSpec(
    id="TL",
    s_m=200.0,
    cycle_s=90.0,
    offset_s=7.0,
    phases=[
        PlanPhase(state="red", duration_s=20.0),
        PlanPhase(state="green", duration_s=40.0),
        PlanPhase(state="yellow", duration_s=4.0),
        PlanPhase(state="red", duration_s=26.0),
    ],
)


def test_colours_by_hand() -> None:
    c = FixedTimeController(SPEC, "road")
    assert c.colour_at(7.0) == "red"
    assert c.colour_at(26.99) == "red"
    assert c.colour_at(27.0) == "green"
    assert c.colour_at(66.99) == "green"
    assert c.colour_at(67.0) == "yellow"
    assert c.colour_at(71.0) == "red"
    assert c.colour_at(-60.0) == "green"  # 27 - 90 <= -60 < 67 - 90
    # The red at the end of a cycle and the red at the start of the next are one phase.
    ph = c.phase_at(80.0)
    assert (ph.colour, ph.start_s, ph.end_s) == ("red", 71.0, 117.0)
    assert c.green_over(30.0, 66.0) and not c.green_over(30.0, 67.5)
    assert c.next_green_start(80.0) == 117.0
    assert c.next_green_start(40.0) == 40.0


@settings(max_examples=300, deadline=None)
@given(t=st.floats(-1000.0, 5000.0))
def test_agrees_with_plan_events(t: float) -> None:
    c = FixedTimeController(SPEC, "road")
    current = plan_events(SPEC.plan(), t)[0]
    ph = c.phase_at(t)
    assert ph.colour == current.state
    assert ph.start_s == pytest.approx(current.start)
    assert ph.end_s == pytest.approx(current.end)


def test_phases_tile_an_interval() -> None:
    c = FixedTimeController(SPEC, "road")
    phases = c.phases(0.0, 400.0)
    assert phases[0].start_s == 0.0 and phases[-1].end_s == 400.0
    for a, b in itertools.pairwise(phases):
        assert a.end_s == b.start_s and a.colour != b.colour


def test_all_green_plan_never_switches() -> None:
    spec = SignalSpec(
        id="G", s_m=10.0, cycle_s=60.0, phases=[PlanPhase(state="green", duration_s=60.0)]
    )
    c = FixedTimeController(spec, "road")
    assert c.green_over(0.0, 1e6)
    assert c.phases(0.0, 100.0)[0].colour == "green"


def test_spat_and_cached_signal_state() -> None:
    c = FixedTimeController(SPEC, "road", refresh_s=1.0)
    spat = c.spat(30.0)
    assert isinstance(spat, SpatUpdate)
    assert spat.events[0].state == "green" and spat.events[0].min_end == 67.0
    assert spat.plan == SPEC.plan()
    s1 = c.signal_state(30.0)
    assert c.signal_state(30.5) is s1  # same phase, within the refresh period: no rebuild
    s2 = c.signal_state(31.2)
    assert s2 is not s1 and s2.timestamp == 31.2  # refreshed
    s3 = c.signal_state(67.0)
    assert s3.events[0].state == "yellow"  # a phase change rebuilds at once
    assert not s3.stale and s3.road_id == "road" and s3.s_m == 200.0
