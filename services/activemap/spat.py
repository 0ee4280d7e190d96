"""SPaT validation and the signal states the active map publishes (paper, Table INP_TL:
"Traffic Light Phase and Timing"; KEYSPACE.md `SpatUpdate` -> `SignalState`).

Signal timing comes only from SPaT. The model (`SpatUpdate`) already refuses malformed
updates, events out of order and ends before starts; on top of that an update is refused when

- its signal is not in the static map (`unknown-signal`);
- it is older than the current update of its signal (`older-than-current`), or has the same
  timestamp (`duplicate`: the first one received wins);
- it carries no plan and every one of its events ended at or before its own timestamp
  (`expired`: it says nothing about the present).

The newest accepted update per signal is kept. Its state at time `now` (see `events_at`):
events that ended at or before `now` are dropped; when the update carries a fixed-time plan,
phases from the plan are appended after the last event until `future_boundaries` phase ends
lie after `now` (the contract asks for at least three; the default, six, lists two full cycles
of a two-phase plan, so two green phases of each light are always known).

Staleness: a signal is `stale` until its first update, and again when `now` is more than
`timeout_s` after the timestamp of its current update (`now` is the site clock of message
times, see `services.activemap.clock`).
"""

from collections.abc import Iterable
from dataclasses import dataclass

from services.common.rejects import MessageError
from services.common.signal_timing import DEFAULT_FUTURE_BOUNDARIES, plan_events
from services.contract import FixedTimePlan, MovementEvent, SignalState, SpatUpdate

MIN_FUTURE_BOUNDARIES = 3
"""Phase boundaries after now that a signal with a plan must list (KEYSPACE.md)."""


@dataclass(frozen=True)
class SignalSite:
    """Static data of one signal: where its stop line is."""

    signal_id: str
    road_id: str
    s_m: float


@dataclass(frozen=True)
class _Current:
    update: SpatUpdate
    received_at: float


def _future_ends(events: Iterable[MovementEvent], now: float) -> int:
    return sum(1 for e in events if e.end is not None and e.end > now)


def _extend(
    kept: list[MovementEvent], plan: FixedTimePlan, now: float, boundaries: int
) -> list[MovementEvent]:
    """`kept` followed by plan phases from the end of its last event (or from `now`)."""
    start = now
    if kept:
        last_end = kept[-1].end
        if last_end is None:
            return kept  # an open-ended phase: the plan cannot be aligned after it
        start = max(now, last_end)
    wanted = boundaries - _future_ends(kept, now)
    while True:
        if wanted <= 0:
            return kept
        ext = plan_events(plan, start, min_future_boundaries=wanted)
        out = list(kept)
        first = ext[0]
        if kept:
            last = kept[-1]
            if first.state == last.state:
                # Same colour across the junction: one phase, ending where the plan says.
                out[-1] = MovementEvent(
                    state=last.state,
                    start=last.start,
                    min_end=first.min_end,
                    max_end=first.max_end,
                    likely_end=first.likely_end,
                )
            else:
                clipped = start if first.start is None else max(first.start, start)
                out.append(first.model_copy(update={"start": clipped}))
        else:
            out.append(first)
        out.extend(ext[1:])
        if _future_ends(out, now) >= boundaries:
            return out
        wanted += 1


def events_at(
    events: list[MovementEvent],
    plan: FixedTimePlan | None,
    now: float,
    future_boundaries: int = DEFAULT_FUTURE_BOUNDARIES,
) -> list[MovementEvent]:
    """The events of an update as seen at `now` (s): those still running or ahead, then
    phases from `plan` (if any) until `future_boundaries` phase ends lie after `now`.

    Choices: an event is dropped once its end (`likely_end`, else `min_end`, else `max_end`)
    is at or before `now`; events with an unknown end are kept and stop the extension (the
    plan cannot be aligned after them). Plan phases start at the last event's end (or at the
    plan phase containing `now` when no event is left); if the first of them has the colour
    of the last event, the two are merged into one phase ending where the plan says.
    """
    kept = [e for e in events if e.end is None or e.end > now]
    if plan is None:
        return kept
    return _extend(kept, plan, now, future_boundaries)


class SpatTable:
    """The newest valid SPaT of every signal of the static map."""

    def __init__(
        self,
        signals: Iterable[SignalSite],
        timeout_s: float,
        future_boundaries: int = DEFAULT_FUTURE_BOUNDARIES,
    ) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        if future_boundaries < MIN_FUTURE_BOUNDARIES:
            raise ValueError(f"future_boundaries must be >= {MIN_FUTURE_BOUNDARIES}")
        self.sites = {s.signal_id: s for s in signals}
        self.timeout_s = timeout_s
        self.future_boundaries = future_boundaries
        self._current: dict[str, _Current] = {}

    def validate(self, update: SpatUpdate) -> None:
        """Raise `MessageError` if `update` cannot replace its signal's current one."""
        if update.signal_id not in self.sites:
            raise MessageError("unknown-signal", f"signal {update.signal_id!r} is not in the map")
        current = self._current.get(update.signal_id)
        if current is not None:
            ts = current.update.timestamp
            if update.timestamp < ts:
                raise MessageError(
                    "older-than-current",
                    f"{update.signal_id}: timestamp {update.timestamp} is older than the "
                    f"current update's {ts}",
                )
            if update.timestamp == ts:
                raise MessageError("duplicate", f"{update.signal_id}: timestamp {ts} already held")
        if update.plan is None and all(
            e.end is not None and e.end <= update.timestamp for e in update.events
        ):
            raise MessageError(
                "expired",
                f"{update.signal_id}: every event ended by the update's timestamp "
                f"{update.timestamp} and there is no plan",
            )

    def accept(self, update: SpatUpdate, received_at: float) -> None:
        """Validate `update` and make it its signal's current one; raise `MessageError` if not."""
        self.validate(update)
        self._current[update.signal_id] = _Current(update, received_at)

    def current(self, signal_id: str) -> SpatUpdate | None:
        """The current update of a signal, if any."""
        cur = self._current.get(signal_id)
        return cur.update if cur else None

    def is_stale(self, signal_id: str, now: float | None) -> bool:
        """No update yet, or the current one is more than `timeout_s` older than `now`."""
        cur = self._current.get(signal_id)
        if cur is None:
            return True
        return now is not None and now - cur.update.timestamp > self.timeout_s

    def state(self, signal_id: str, now: float | None) -> SignalState:
        """The `SignalState` of one signal at `now` (s; None: no message time known yet)."""
        site = self.sites[signal_id]
        cur = self._current.get(signal_id)
        if cur is None:
            return SignalState(
                signal_id=signal_id,
                road_id=site.road_id,
                s_m=site.s_m,
                timestamp=None,
                received_at=None,
                stale=True,
            )
        update = cur.update
        t = update.timestamp if now is None else now
        return SignalState(
            signal_id=signal_id,
            road_id=site.road_id,
            s_m=site.s_m,
            timestamp=update.timestamp,
            received_at=cur.received_at,
            stale=self.is_stale(signal_id, t),
            events=events_at(update.events, update.plan, t, self.future_boundaries),
            plan=update.plan,
            source=update.source,
        )

    def states(self, now: float | None) -> dict[str, SignalState]:
        """Every signal of the static map, by id."""
        return {sid: self.state(sid, now) for sid in self.sites}
