"""Phases of a fixed-time plan as J2735-style `MovementEvent`s.

A plan's phase list starts at `offset_s + k * cycle_s` for every integer k. At time t the current
phase is found from the position in the cycle, u = (t - offset_s) mod cycle_s; consecutive phases
of the same colour (a red at the end of the cycle followed by a red at its start) are merged,
because no switch happens between them. Used by the simulator's controllers (to publish SPaT),
by the active map (to fill in future phases) and by `tla advise` (to evaluate a scenario).
"""

import math

from services.contract.models import FixedTimePlan, MovementEvent, SignalState, SpatUpdate

DEFAULT_FUTURE_BOUNDARIES = 6
"""Phase boundaries after t listed by default (the contract asks for at least three)."""


def plan_events(
    plan: FixedTimePlan,
    t: float,
    min_future_boundaries: int = DEFAULT_FUTURE_BOUNDARIES,
    until: float | None = None,
) -> list[MovementEvent]:
    """The current phase at time `t` (s) and the following ones.

    Lists phases until at least `min_future_boundaries` phase ends lie after `t` and, if
    `until` is given, until a phase ends at or after `until`. All ends are exact
    (min_end = max_end = likely_end), as a fixed-time controller guarantees them.
    """
    if len({p.state for p in plan.phases}) == 1:
        # A plan of one colour never switches: one open-ended event.
        return [MovementEvent(state=plan.phases[0].state, start=None, min_end=None)]
    n = len(plan.phases)
    cycle_start = plan.offset_s + math.floor((t - plan.offset_s) / plan.cycle_s) * plan.cycle_s
    # Find the phase containing t.
    k, start = 0, cycle_start
    while start + plan.phases[k].duration_s <= t:
        start += plan.phases[k].duration_s
        k += 1
        if k == n:
            k = 0
    state, end = plan.phases[k].state, start + plan.phases[k].duration_s
    # Merge backwards into earlier phases of the same colour (across the cycle start).
    j = (k - 1) % n
    while plan.phases[j].state == state:
        start -= plan.phases[j].duration_s
        j = (j - 1) % n
    events: list[MovementEvent] = []
    k = (k + 1) % n
    while True:
        while plan.phases[k].state == state:
            end += plan.phases[k].duration_s
            k = (k + 1) % n
        events.append(
            MovementEvent(state=state, start=start, min_end=end, max_end=end, likely_end=end)
        )
        if len(events) >= min_future_boundaries and (until is None or end >= until):
            return events
        state, start, end = plan.phases[k].state, end, end + plan.phases[k].duration_s
        k = (k + 1) % n


def spat_from_plan(
    signal_id: str, plan: FixedTimePlan, t: float, source: str = "fixed-time"
) -> SpatUpdate:
    """The SPaT a fixed-time controller sends at time `t`: its events and its plan."""
    return SpatUpdate(
        signal_id=signal_id,
        timestamp=t,
        events=plan_events(plan, t),
        plan=plan,
        source=source,
    )


def signal_state_from_plan(
    signal_id: str, road_id: str, s_m: float, plan: FixedTimePlan, t: float
) -> SignalState:
    """A fresh `SignalState` at time `t` straight from a fixed-time plan (in-process runs)."""
    return SignalState(
        signal_id=signal_id,
        road_id=road_id,
        s_m=s_m,
        timestamp=t,
        received_at=t,
        stale=False,
        events=plan_events(plan, t),
        plan=plan,
        source="fixed-time",
    )
