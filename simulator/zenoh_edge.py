"""The edge of a lock-step run through the real services (`tla scenario run --via-zenoh`).

`LockstepBus` is the simulator's side of one site's key space: it publishes SPaT on
`tla/{site}/ingest/spat/{signal}` and waits until the active map has answered each update on
`tla/{site}/map/signal/{signal}` (a `SignalState` with that timestamp) and every advisory
instance has taken in as many `SignalState`s as the simulator received (their counters,
`tla/{site}/stats/advisory/*`: the advisory applies map updates on its own thread, so the
active map's answer alone does not mean the advisory has it), publishes vehicle samples on
`tla/{site}/vehicle/{id}/can|gps|tyre`, and collects the `Advisory`s of
`tla/{site}/vehicle/*/advisory` by (vehicle, `sample_timestamp`).

`ZenohEdge` is a `simulator.edge.VehicleEdge`. At each control step it is handed the messages
the link delivered to the edge (the scenario's latency and loss stay applied in simulated time
by the runner's link model, exactly as in process) and:
1. publishes the SPaT due at the time of the oldest sample delivered (without one: the step
   time minus the latency, before which no later delivery was taken), and waits for the active
   map's answers. Choice: this is the time at which the in-process edge refreshes its signal
   data, and it guarantees that no decision sees a signal state from its own future (a state
   whose current phase starts after the fix would hide the green the vehicle is in);
2. publishes the delivered samples in arrival order (CAN and tyre before the GPS fix of the
   same step, as the sensors produce them), stamped `epoch + t`;
3. waits until every GPS fix published has its advisory, or `deadline_s` of wall time (a miss:
   that fix gets no advice, as if the advice were lost); an advisory arriving after its
   deadline is dropped and counted as late;
4. returns the advices (`simulator.remote_driver.advice_from_advisory`), each leaving the edge
   when its fix arrived, for the runner to send down the link.
The vehicle's liveliness token `tla/{site}/alive/vehicle/{id}` is held from the edge's creation
(the vehicle enters the road) until `close` (it leaves it, or the scenario ends).
"""

import logging
import math
import threading
import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import zenoh

from services.common.counters import Counters
from services.common.rejects import MessageError
from services.common.zenoh_io import Declared, decode_sample, put_model
from services.contract import DecodeError, decode, keys
from services.contract.models import (
    Advisory,
    CanSample,
    GpsSample,
    Reason,
    ServiceStats,
    SignalState,
    SpatUpdate,
    TyreSample,
)
from simulator.drivers.base import Advice
from simulator.edge import EdgeStats, VehicleMessage
from simulator.remote_driver import advice_from_advisory
from simulator.spat_feed import SpatFeed

SERVICE = "simulator"
DEFAULT_DEADLINE_S = 2.0
"""Wall time a step waits for its advisories, s."""
SPAT_ANSWER_TIMEOUT_S = 10.0
"""Wall time the first SPaT of a run waits for the active map's answer, s."""
STATS_TIMEOUT_S = 1.0
"""Wall time a get of the advisories' counters waits, s."""
BASELINE_TRIES = 20

log = logging.getLogger("tla.simulator")


class LockstepError(RuntimeError):
    """The services do not answer as a lock-step run needs (a fatal set-up problem)."""


class _Inbox:
    """Advisories received, by (vehicle, sample_timestamp), with a condition to wait on."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.box: dict[tuple[str, float], Advisory] = {}
        self.vehicles: set[str] = set()

    def put(self, advisory: Advisory) -> None:
        with self.cond:
            if advisory.vehicle_id in self.vehicles:
                self.box[(advisory.vehicle_id, advisory.sample_timestamp)] = advisory
                self.cond.notify_all()

    def take(
        self, vehicle: str, stamps: Collection[float], timeout_s: float
    ) -> dict[float, Advisory]:
        deadline = time.monotonic() + timeout_s
        box = self.box
        with self.cond:
            while not all((vehicle, ts) in box for ts in stamps):
                left = deadline - time.monotonic()
                if left <= 0.0:
                    break
                self.cond.wait(left)
            return {ts: box.pop((vehicle, ts)) for ts in stamps if (vehicle, ts) in box}

    def drop(self, vehicle: str) -> int:
        with self.cond:
            stale = [k for k in self.box if k[0] == vehicle]
            for k in stale:
                del self.box[k]
            return len(stale)

    def watch(self, vehicle: str, on: bool) -> None:
        with self.cond:
            if on:
                self.vehicles.add(vehicle)
            else:
                self.vehicles.discard(vehicle)


class _Echo:
    """The newest `SignalState.timestamp` the active map published per signal."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.latest: dict[str, float] = {}
        self.stale: dict[str, bool] = {}
        self.count = 0
        """`SignalState` messages received (every one the active map published)"""

    def put(self, state: SignalState) -> None:
        with self.cond:
            self.count += 1
            if state.timestamp is None:
                return
            if state.timestamp >= self.latest.get(state.signal_id, -math.inf):
                self.latest[state.signal_id] = state.timestamp
                self.stale[state.signal_id] = state.stale
                self.cond.notify_all()

    def wait(self, wanted: dict[str, float], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        latest = self.latest
        with self.cond:
            while not all(latest.get(s, -math.inf) >= t for s, t in wanted.items()):
                left = deadline - time.monotonic()
                if left <= 0.0:
                    return False
                self.cond.wait(left)
        return True


class LockstepBus:
    """Publishes a lock-step run's messages on one site and collects the answers."""

    def __init__(self, session: zenoh.Session, site: str, counters: Counters) -> None:
        self.session = session
        self.site = site
        self.counters = counters
        self.high_water: float | None = None
        """Latest timestamp published on this site (None: nothing yet), s."""
        self._inbox = _Inbox()
        self._echo = _Echo()
        self._keys: dict[tuple[str, type], str] = {}
        self._baseline: tuple[int, dict[str, int]] | None = None
        self._declared = Declared()
        self._declared.add(
            session.declare_subscriber(keys.VEHICLE_ADVISORY.wildcard(site=site), self._on_advisory)
        )
        self._declared.add(
            session.declare_subscriber(keys.MAP_SIGNAL.wildcard(site=site), self._on_signal)
        )

    def _on_advisory(self, sample: zenoh.Sample) -> None:
        try:
            advisory = decode_sample(sample, keys.VEHICLE_ADVISORY, Advisory)
        except MessageError as exc:
            self.counters.reject(keys.VEHICLE_ADVISORY.name, exc.reason, str(exc))
            return
        self.counters.accept(keys.VEHICLE_ADVISORY.name)
        self._inbox.put(advisory)

    def _on_signal(self, sample: zenoh.Sample) -> None:
        try:
            state = decode_sample(sample, keys.MAP_SIGNAL, SignalState)
        except MessageError as exc:
            self.counters.reject(keys.MAP_SIGNAL.name, exc.reason, str(exc))
            with self._echo.cond:
                self._echo.count += 1  # the advisory counts it too (as rejected)
            return
        self._echo.put(state)

    def advisory_map_counts(self) -> dict[str, int]:
        """Per advisory instance of the site, the `SignalState` messages it took in
        (accepted or rejected, from its `ServiceStats`)."""
        out: dict[str, int] = {}
        selector = keys.STATS.wildcard(site=self.site, service="advisory")
        for reply in self.session.get(selector, timeout=STATS_TIMEOUT_S):
            if reply.ok is None:
                continue
            try:
                stats = decode(ServiceStats, reply.ok.payload.to_bytes(), str(reply.ok.encoding))
            except DecodeError:
                continue
            name = keys.MAP_SIGNAL.name
            taken = stats.accepted.get(name, 0) + sum(stats.rejected.get(name, {}).values())
            out[stats.instance] = taken
        return out

    def reset(self) -> None:
        """The services were restarted: forget the site's time and the advisories' counts."""
        self.high_water = None
        self._baseline = None

    def _take_baseline(self) -> tuple[int, dict[str, int]]:
        """(SignalStates received, advisories' counts) at a quiet moment (none arriving while
        the counts were read; after `BASELINE_TRIES` busy ones, the last reading)."""
        for _ in range(BASELINE_TRIES):
            before = self._echo.count
            counts = self.advisory_map_counts()
            if self._echo.count == before:
                break
        return before, counts

    def _advisories_caught_up(self, timeout_s: float) -> bool:
        if self._baseline is None:
            return True
        seen0, counts0 = self._baseline
        if not counts0:
            return True
        deadline = time.monotonic() + timeout_s
        while True:
            with self._echo.cond:
                grown = self._echo.count - seen0
            counts = self.advisory_map_counts()
            if all(counts.get(i, -1) >= c + grown for i, c in counts0.items()):
                return True
            if time.monotonic() > deadline:
                return False
            time.sleep(0.0005)

    def _seen(self, t: float) -> None:
        if self.high_water is None or t > self.high_water:
            self.high_water = t

    def publish_spat(self, updates: Sequence[SpatUpdate], timeout_s: float) -> str | None:
        """Publish `updates`, wait until the active map answered each and the advisories took
        its answers in (see the module docstring); None, or on timeout who did not answer."""
        if self._baseline is None:
            self._baseline = self._take_baseline()
        for update in updates:
            key = keys.SPAT_INGEST.key(site=self.site, signal=update.signal_id)
            put_model(self.session, key, update)
            self._seen(update.timestamp)
        if not self._echo.wait({u.signal_id: u.timestamp for u in updates}, timeout_s):
            return "the active map"
        if not self._advisories_caught_up(timeout_s):
            return "an advisory"
        return None

    def stale(self, signal_ids: Collection[str]) -> list[str]:
        """Those of `signal_ids` whose newest answered state the active map calls stale."""
        with self._echo.cond:
            return [s for s in signal_ids if self._echo.stale.get(s, False)]

    def publish(self, message: VehicleMessage) -> None:
        """Publish one vehicle sample on its key."""
        kind = type(message)
        key = self._keys.get((message.vehicle_id, kind))
        if key is None:
            pattern = {
                CanSample: keys.VEHICLE_CAN,
                GpsSample: keys.VEHICLE_GPS,
                TyreSample: keys.VEHICLE_TYRE,
            }[kind]
            key = pattern.key(site=self.site, vehicle=message.vehicle_id)
            self._keys[(message.vehicle_id, kind)] = key
        put_model(self.session, key, message)
        self._seen(message.timestamp)

    def take(
        self, vehicle: str, stamps: Collection[float], timeout_s: float
    ) -> dict[float, Advisory]:
        """The advisories of `vehicle` answering the fixes stamped `stamps`, waiting at most
        `timeout_s` for all of them (those that came are returned)."""
        return self._inbox.take(vehicle, stamps, timeout_s)

    def drop(self, vehicle: str) -> int:
        """Forget the advisories of `vehicle` not taken (late ones); returns how many."""
        return self._inbox.drop(vehicle)

    def enter(self, vehicle: str) -> zenoh.LivelinessToken:
        """A vehicle enters the road: keep its advisories from now on; its liveliness token."""
        self._inbox.watch(vehicle, True)
        key = keys.ALIVE_VEHICLE.key(site=self.site, vehicle=vehicle)
        return self.session.liveliness().declare_token(key)

    def leave(self, vehicle: str, token: zenoh.LivelinessToken) -> int:
        """The vehicle left: its token goes; returns how many of its advisories were not
        taken (late ones), which are forgotten."""
        token.undeclare()  # type: ignore[no-untyped-call]
        self._inbox.watch(vehicle, False)
        return self._inbox.drop(vehicle)

    def close(self) -> None:
        """Undeclare the subscribers."""
        self._declared.close()


@dataclass
class ZenohEdgeStats:
    """What went through Zenoh for one vehicle's run."""

    steps: int = 0
    fixes: int = 0
    advisories: int = 0
    misses: int = 0
    late: int = 0
    no_advice: int = 0
    wrong_mode: int = 0
    spat_updates: int = 0
    spat_unanswered: int = 0
    round_trip_ms: list[float] = field(default_factory=list)
    wall_s: float = 0.0


class ZenohEdge:
    """The edge of one vehicle's lock-step run (see the module docstring)."""

    def __init__(
        self,
        bus: LockstepBus,
        vehicle_id: str,
        feed: SpatFeed,
        *,
        start_s: float,
        latency_s: float,
        mode: str,
        deadline_s: float = DEFAULT_DEADLINE_S,
    ) -> None:
        self.bus = bus
        self.vehicle_id = vehicle_id
        self.feed = feed
        self.latency_s = latency_s
        self.mode = mode
        self.deadline_s = deadline_s
        self.stats = EdgeStats()
        self.zenoh = ZenohEdgeStats()
        self._started = time.perf_counter()
        first = feed.updates(start_s)
        silent = bus.publish_spat(first, SPAT_ANSWER_TIMEOUT_S)
        if silent == "the active map":
            raise LockstepError(
                f"the active map of site {bus.site!r} did not answer the SPaT of "
                f"{', '.join(u.signal_id for u in first)} within {SPAT_ANSWER_TIMEOUT_S:g} s "
                "(is it running with this scenario's map, and not fed by another simulator?)"
            )
        if silent is not None:
            raise LockstepError(
                f"an advisory of site {bus.site!r} did not take in the signal states within "
                f"{SPAT_ANSWER_TIMEOUT_S:g} s (counters of {keys.STATS.wildcard(site=bus.site)})"
            )
        stale = bus.stale([u.signal_id for u in first])
        if stale:
            raise LockstepError(
                f"the active map of site {bus.site!r} calls the fresh SPaT of {', '.join(stale)} "
                "stale: its clock is ahead of this run (another simulator feeds that site?)"
            )
        self.zenoh.spat_updates += len(first)
        self._token: zenoh.LivelinessToken | None = bus.enter(vehicle_id)

    def _shift(self, message: VehicleMessage) -> VehicleMessage:
        epoch = self.feed.epoch_s
        if epoch == 0.0:
            return message
        return message.model_copy(update={"timestamp": message.timestamp + epoch})

    def exchange(
        self, t_s: float, arrivals: Sequence[tuple[float, VehicleMessage]]
    ) -> list[tuple[float, Advice]]:
        """One lock-step exchange with the services (see the module docstring)."""
        z = self.zenoh
        z.steps += 1
        spat_t = min((m.timestamp for _, m in arrivals), default=t_s - self.latency_s)
        updates = self.feed.updates(spat_t)
        if updates:
            z.spat_updates += len(updates)
            if self.bus.publish_spat(updates, self.deadline_s) is not None:
                z.spat_unanswered += 1
        if not arrivals:
            return []
        z.late += self.bus.drop(self.vehicle_id)
        t0 = time.perf_counter()
        fixes: list[tuple[float, float, float]] = []  # (published stamp, arrival, sample time)
        for arrived_at, message in arrivals:
            published = self._shift(message)
            self.bus.publish(published)
            if isinstance(message, GpsSample):
                fixes.append((published.timestamp, arrived_at, message.timestamp))
        if not fixes:
            return []
        got = self.bus.take(self.vehicle_id, [f[0] for f in fixes], self.deadline_s)
        z.round_trip_ms.append((time.perf_counter() - t0) * 1e3)
        out: list[tuple[float, Advice]] = []
        for stamp, arrived_at, sample_t in fixes:
            z.fixes += 1
            self.stats.samples += 1
            advisory = got.get(stamp)
            if advisory is None:
                z.misses += 1
                continue
            z.advisories += 1
            if advisory.mode != self.mode:
                z.wrong_mode += 1
            self.stats.compute_ms.append(advisory.compute_ms)
            advice = advice_from_advisory(advisory, sample_t)
            if advice is None:
                z.no_advice += 1
                if advisory.reason == Reason.OFF_ROAD.value:
                    self.stats.off_road += 1
                continue
            self.stats.advices += 1
            out.append((arrived_at, advice))
        return out

    def close(self) -> None:
        """The vehicle left the road: its token goes, late advisories are counted."""
        if self._token is not None:
            self.zenoh.late += self.bus.leave(self.vehicle_id, self._token)
            self._token = None
            self.zenoh.wall_s = time.perf_counter() - self._started
