"""A signal's phase timeline for the time–space diagram: past phases as seen, future as told.

A `SignalState` carries the current phase and the predicted ones, never the past; the
operator's diagram also shows the phases of the last minutes. `merge_timeline` keeps the
phases already seen before the new message's first phase starts and replaces everything from
there on by the new message's phases (the newest information wins).

Choices (the paper and KEYSPACE.md are silent):
- a phase's end is `MovementEvent.end` (likely_end, else min_end, else max_end);
- a phase without `start` starts where the previous one ends; the first one, at `t_now`;
- a phase without an end is open-ended (`end=None`), and phases after it cannot be placed,
  so they are left out;
- a new first phase of the same colour as the last kept one continues it (one bar, not two);
- phases that ended before `keep_from` are dropped (bounded memory).
"""

from collections.abc import Sequence
from dataclasses import dataclass

from services.contract import MovementEvent

TIME_EPS_S = 1e-6


@dataclass(frozen=True)
class Phase:
    """One phase of a signal over [start, end), site time, s; `end=None`: open-ended."""

    state: str
    start: float
    end: float | None

    def covers(self, t: float) -> bool:
        """Whether site time `t` (s) lies in this phase."""
        return self.start <= t and (self.end is None or t < self.end)


def phases_from_events(events: Sequence[MovementEvent], t_now: float) -> list[Phase]:
    """The events of one message as placed phases (see the module docstring), site time, s."""
    phases: list[Phase] = []
    cursor: float | None = t_now
    for k, ev in enumerate(events):
        start = ev.start if ev.start is not None else cursor
        if start is None:
            break
        if k > 0 and phases[-1].end is not None:
            start = max(start, phases[-1].end)
        end = ev.end
        if end is not None and end < start:
            end = start
        phases.append(Phase(ev.state, start, end))
        cursor = end
        if end is None:
            break
    return phases


def merge_timeline(
    history: Sequence[Phase],
    events: Sequence[MovementEvent],
    t_now: float,
    keep_from: float,
) -> list[Phase]:
    """`history` up to where the new `events` begin, then the new phases; site time, s.

    The result is ordered, its phases do not overlap, and none ends before `keep_from`.
    With no placeable events, `history` is returned trimmed.
    """
    new = phases_from_events(events, t_now)
    if not new:
        return [p for p in history if p.end is None or p.end >= keep_from]
    cut = new[0].start
    kept: list[Phase] = []
    for p in history:
        if p.start >= cut - TIME_EPS_S:
            break
        end = cut if p.end is None or p.end > cut else p.end
        kept.append(Phase(p.state, p.start, end))
    if kept and kept[-1].state == new[0].state and kept[-1].end is not None:
        if abs(kept[-1].end - cut) <= TIME_EPS_S:
            first = kept.pop()
            new[0] = Phase(new[0].state, first.start, new[0].end)
    return [p for p in (*kept, *new) if p.end is None or p.end >= keep_from]


def phase_at(phases: Sequence[Phase], t: float) -> Phase | None:
    """The phase covering site time `t` (s), or None when the timeline says nothing about t."""
    for p in phases:
        if p.covers(t):
            return p
    return None


def next_switch(events: Sequence[MovementEvent], t: float) -> tuple[str | None, float | None]:
    """(colour now, time of the next phase end after `t`) from a message's events, site time.

    The colour is that of the first event not yet ended at `t` (None: all ended); the switch
    time is that event's end (None: unknown or open-ended).
    """
    for ph in phases_from_events(events, t):
        if ph.end is None or ph.end > t:
            return ph.state, ph.end
    return None, None
