"""The advisory service on Zenoh: one actor per vehicle, one advisory per GPS sample.

Subscribes (site `{site}`):
  `tla/{site}/map/road/*`, `.../map/signal/*`, `.../map/friction/*` into a `SiteMap`, with a
  `get` on `tla/{site}/map/**` at start, whenever an active map's liveliness token
  `tla/{site}/alive/activemap/*` appears (or is first seen), and every second while no road is
  known, so it works whichever of it and the active map starts first (the active map publishes
  its road once at start, and a session that has just opened may publish before it has learnt
  of our subscribers, or query before it knows the queryables: that put or get finds nothing);
  `tla/{site}/vehicle/*/*` for the GPS and CAN samples (other vehicle topics are ignored); the
  vehicles' liveliness tokens `tla/{site}/alive/vehicle/*`.
Publishes:
  `tla/{site}/vehicle/{id}/advisory`: one `Advisory` per GPS sample served (see below), with
  `sample_timestamp` = the fix's timestamp and `compute_ms` = the decision's own time.
Answers:
  `tla/{site}/stats/advisory/{instance}` (`ServiceStats`: accepted/rejected per key pattern and
  reason; `vehicle-gps` rejections include `superseded`, fixes replaced by a newer one of the
  same vehicle before they were served).
Liveliness: `tla/{site}/alive/advisory/{instance}`, declared last.

Threads: GPS and CAN samples arrive on one subscriber (`tla/{site}/vehicle/*/*`, other
topics ignored) whose ring channel (`INTAKE_CAPACITY`) one intake thread drains: it decodes,
checks and files every sample in the order received, so a vehicle's CAN sample is filed before
the fix it sent right after it (two subscribers, each with its own thread, filed about a third
of such pairs in reverse order). The intake takes every sample waiting at once, under the GIL,
instead of one Python callback per sample: a callback must win the GIL from a busy worker for
each sample (up to the 5 ms switch interval each), and under load that starved the intake —
samples queued in Zenoh for seconds while the mailboxes saw none to replace. The decisions run
on `workers` worker threads, never on Zenoh's threads. Each vehicle has a one-slot mailbox
holding only its newest fix (an advice for an old position is worthless): a newer fix replaces
an unserved one, which is counted as superseded. A vehicle is served by one worker at a time,
so its actor needs no lock.
With `--shard k/N` samples of vehicles outside the shard are dropped by key, before decoding
(each replica still receives every sample: the router's load grows with the replicas).
An actor is created on a vehicle's first sample and dropped when its liveliness token goes away
or after `vehicle_timeout_s` of silence (wall clock: this is housekeeping, not the algorithm).
Samples are refused (counted, nothing published) when their payload's `vehicle_id` differs from
the key's (`id-mismatch`), or they do not decode.
"""

import asyncio
import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import zenoh

from services.advisory.engine import EngineConfig, Optimizer, VehicleAdvisor
from services.advisory.sharding import Shard
from services.advisory.site_map import SiteMap
from services.common.counters import Counters
from services.common.rejects import MessageError
from services.common.zenoh_io import (
    Declared,
    declare_alive,
    declare_stats_queryable,
    decode_sample,
    put_model,
)
from services.contract import (
    Advisory,
    CanSample,
    DecodeError,
    FrictionProfile,
    GpsSample,
    Reason,
    Road,
    SignalState,
    decode,
    keys,
)
from services.contract.ids import InvalidIdError
from services.contract.keys import KeyPattern
from services.contract.models import Contract

SERVICE = "advisory"
KEY_CACHE_SIZE = 100_000
"""Vehicle keys whose parsed id and shard ownership are remembered (the cache is emptied when
full)."""
INTAKE_CAPACITY = 16_384
"""GPS and CAN samples waiting for the intake thread at most (about 0.8 s of 1,000 vehicles);
beyond, the ring drops the oldest, uncounted (choice: a FIFO that blocks when full also blocked
Zenoh's thread, which stalled this session's own publications for seconds: measured, an
overload left the next, lighter, bench levels with no advisory at all)."""
ACTIVEMAP_SERVICE = "activemap"
"""The active map's service name in its liveliness token (`services.activemap.service`)."""
DEFAULT_VEHICLE_TIMEOUT_S = 30.0
INITIAL_GET_TIMEOUT_S = 2.0

log = logging.getLogger("tla.advisory")

V = TypeVar("V", GpsSample, CanSample)

_MAP_PATTERNS: tuple[tuple[KeyPattern, type[Contract]], ...] = (
    (keys.MAP_ROAD, Road),
    (keys.MAP_SIGNAL, SignalState),
    (keys.MAP_FRICTION, FrictionProfile),
)


@dataclass
class _Actor:
    advisor: VehicleAdvisor
    advisory_key: str
    last_seen: float
    mailbox: GpsSample | None = None
    queued: bool = False
    busy: bool = False
    served: int = 0
    extra: dict[str, object] = field(default_factory=dict)


class AdvisoryService:
    """Advice for every vehicle of a site (or of one shard of it)."""

    def __init__(
        self,
        session: zenoh.Session,
        *,
        site: str,
        instance: str,
        config: EngineConfig | None = None,
        shard: Shard | None = None,
        workers: int = 1,
        spat_timeout_s: float | None = None,
        vehicle_timeout_s: float = DEFAULT_VEHICLE_TIMEOUT_S,
    ) -> None:
        if workers < 0:
            raise ValueError("workers must be >= 0")
        self.session = session
        self.site = site
        self.instance = instance
        self.config = config or EngineConfig()
        self.shard = shard or Shard()
        self.workers = workers
        self.vehicle_timeout_s = vehicle_timeout_s
        self.site_map = SiteMap() if spat_timeout_s is None else SiteMap(spat_timeout_s)
        self.counters = Counters(SERVICE, instance)
        self.ready = threading.Event()
        self._declared = Declared()
        self._lock = threading.Lock()
        self._actors: dict[str, _Actor] = {}
        self._owners: dict[str, str | None] = {}
        self._queue: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self._threads: list[threading.Thread] = []
        self._optimizer_factory = _optimizer_factory(self.config.mode)

    # -- map -----------------------------------------------------------------------------

    def _on_map(self, pattern: KeyPattern, model: type[Contract], sample: zenoh.Sample) -> None:
        try:
            message = decode_sample(sample, pattern, model)
        except MessageError as exc:
            self.counters.reject(pattern.name, exc.reason, str(exc))
            return
        self.site_map.update(message)  # type: ignore[arg-type]
        self.counters.accept(pattern.name)

    def _map_callback(
        self, pattern: KeyPattern, model: type[Contract]
    ) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            self._on_map(pattern, model, sample)

        return callback

    def _fetch_map(self) -> None:
        """Get the whole current map (`tla/{site}/map/**`) into the site map."""
        replies = self.session.get(keys.map_all(self.site), timeout=INITIAL_GET_TIMEOUT_S)
        for reply in replies:
            if reply.ok is None:
                continue
            key = str(reply.ok.key_expr)
            for pattern, model in _MAP_PATTERNS:
                if pattern.matches(key):
                    self._on_map(pattern, model, reply.ok)

    def _on_map_alive(self, sample: zenoh.Sample) -> None:
        """An active map appeared: fetch its map, off Zenoh's callback thread."""
        if sample.kind != zenoh.SampleKind.PUT:
            return
        log.info("active map %s is alive: fetching the map", sample.key_expr)
        threading.Thread(target=self._refetch, name="advisory-map-get", daemon=True).start()

    def _refetch(self) -> None:
        try:
            self._fetch_map()
        except zenoh.ZError as exc:  # the session is closing
            log.debug("fetching the map failed: %s", exc)

    # -- vehicles ------------------------------------------------------------------------

    def _vehicle_of(self, key: str, pattern: KeyPattern) -> str | None:
        """The vehicle id in `key` if this shard serves it, else None (a bad key is counted).
        Keys are remembered (at most `KEY_CACHE_SIZE`): a vehicle sends the same two keys."""
        if key in self._owners:
            return self._owners[key]
        try:
            vehicle = pattern.parse(key)["vehicle"]
        except InvalidIdError as exc:
            self.counters.reject(pattern.name, "bad-key", str(exc))
            return None
        owned = vehicle if self.shard.owns(vehicle) else None
        if len(self._owners) >= KEY_CACHE_SIZE:
            self._owners.clear()
        self._owners[key] = owned
        return owned

    @staticmethod
    def _decode(sample: zenoh.Sample, key: str, vehicle: str, model: type[V]) -> V:
        """`services.common.zenoh_io.decode_sample` for a vehicle key already parsed."""
        if sample.kind != zenoh.SampleKind.PUT:
            raise MessageError("bad-kind", f"{key}: {sample.kind} is not a put")
        try:
            message = decode(model, sample.payload.to_bytes(), str(sample.encoding))
        except DecodeError as exc:
            raise MessageError(exc.reason, f"{key}: {exc}") from exc
        if message.vehicle_id != vehicle:
            raise MessageError(
                "id-mismatch",
                f"{key}: payload vehicle_id {message.vehicle_id!r} is not {vehicle!r}",
            )
        return message

    def _actor(self, vehicle: str) -> _Actor:
        actor = self._actors.get(vehicle)
        if actor is None:
            optimizer = self._optimizer_factory(vehicle) if self._optimizer_factory else None
            actor = _Actor(
                VehicleAdvisor(vehicle, self.config, optimizer),
                keys.VEHICLE_ADVISORY.key(site=self.site, vehicle=vehicle),
                time.monotonic(),
            )
            self._actors[vehicle] = actor
            log.info("vehicle %s: actor created", vehicle)
        return actor

    def _vehicle_message(
        self, sample: zenoh.Sample, key: str, pattern: KeyPattern, model: type[V]
    ) -> tuple[str, V] | None:
        """(vehicle id, message) of a vehicle sample of this shard, or None (counted if bad)."""
        vehicle = self._vehicle_of(key, pattern)
        if vehicle is None:
            return None
        try:
            return vehicle, self._decode(sample, key, vehicle, model)
        except MessageError as exc:
            self.counters.reject(pattern.name, exc.reason, str(exc))
            return None

    def _on_gps(self, sample: zenoh.Sample, key: str) -> None:
        filed = self._vehicle_message(sample, key, keys.VEHICLE_GPS, GpsSample)
        if filed is None:
            return
        vehicle, fix = filed
        with self._lock:
            actor = self._actor(vehicle)
            actor.last_seen = time.monotonic()
            if actor.mailbox is not None:
                self.counters.reject(keys.VEHICLE_GPS.name, "superseded", vehicle)
            actor.mailbox = fix
            wake = not actor.queued and not actor.busy
            if wake:
                actor.queued = True
        self.counters.accept(keys.VEHICLE_GPS.name)
        if wake:
            self._queue.put(vehicle)

    def _on_can(self, sample: zenoh.Sample, key: str) -> None:
        filed = self._vehicle_message(sample, key, keys.VEHICLE_CAN, CanSample)
        if filed is None:
            return
        vehicle, can = filed
        with self._lock:
            actor = self._actor(vehicle)
            actor.last_seen = time.monotonic()
            actor.advisor.on_can(can)
        self.counters.accept(keys.VEHICLE_CAN.name)

    def _intake(self, channel: "zenoh.handlers.Handler[zenoh.Sample]") -> None:
        """The intake thread: wait for a sample, then file it and every one already waiting,
        in order; with no worker threads (`workers=0`), serve one ready vehicle whenever
        nothing is waiting. Returns when the subscriber is undeclared (the channel closes)."""
        inline = self.workers == 0
        try:
            while True:
                sample: zenoh.Sample | None = channel.try_recv() if inline else None
                if sample is None:
                    if inline:
                        try:
                            vehicle = self._queue.get_nowait()
                        except queue.Empty:
                            vehicle = None
                        if vehicle is not None:
                            self._serve_vehicle(vehicle)
                            continue
                    sample = channel.recv()
                while sample is not None:
                    self._file(sample)
                    sample = channel.try_recv()
        except zenoh.ZError:  # the channel is closed: the service is stopping
            return

    def _file(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            if key.endswith("/gps"):
                self._on_gps(sample, key)
            elif key.endswith("/can"):
                self._on_can(sample, key)
        except Exception as exc:  # a bug must not stop the intake
            log.exception("filing a sample on %s failed", key)
            self.counters.reject("vehicle", "internal-error", f"{key}: {exc}")

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.DELETE:
            return
        try:
            vehicle = keys.ALIVE_VEHICLE.parse(str(sample.key_expr))["vehicle"]
        except InvalidIdError:
            return
        self.drop(vehicle, "its liveliness token went away")

    def drop(self, vehicle: str, why: str) -> None:
        """Forget a vehicle's actor (its state, warm start and mailbox)."""
        with self._lock:
            actor = self._actors.pop(vehicle, None)
        if actor is not None:
            if actor.advisor.optimizer is not None:
                actor.advisor.optimizer.forget()
            log.info("vehicle %s: actor dropped (%s)", vehicle, why)

    @property
    def vehicles(self) -> list[str]:
        """Vehicles with an actor."""
        with self._lock:
            return sorted(self._actors)

    # -- workers -------------------------------------------------------------------------

    def _work(self) -> None:
        while True:
            vehicle = self._queue.get()
            if vehicle is None:
                return
            self._serve_vehicle(vehicle)

    def _serve_vehicle(self, vehicle: str) -> None:
        """Serve the newest fix in `vehicle`'s mailbox, if any (one thread per vehicle)."""
        with self._lock:
            actor = self._actors.get(vehicle)
            if actor is None:
                return
            actor.queued = False
            fix, actor.mailbox = actor.mailbox, None
            if fix is None:
                return
            actor.busy = True
        try:
            self._serve(actor, fix)
        finally:
            with self._lock:
                actor.busy = False
                again = actor.mailbox is not None and not actor.queued
                if again:
                    actor.queued = True
            if again:
                self._queue.put(vehicle)

    def _serve(self, actor: _Actor, fix: GpsSample) -> None:
        try:
            if not self.site_map.ready:
                advisory = Advisory(
                    vehicle_id=fix.vehicle_id,
                    timestamp=fix.timestamp,
                    sample_timestamp=fix.timestamp,
                    warning="none",
                    reason=Reason.NO_MAP.value,
                    mode="nmpc" if self.config.mode == "nmpc" else "mtla",
                    compute_ms=0.0,
                )
            else:
                advisory = actor.advisor.decide(self.site_map, fix)
            put_model(self.session, actor.advisory_key, advisory)
            actor.served += 1
            self.counters.accept(keys.VEHICLE_ADVISORY.name)
        except Exception as exc:
            log.exception("vehicle %s: decision failed", fix.vehicle_id)
            self.counters.reject(keys.VEHICLE_GPS.name, "internal-error", type(exc).__name__)

    def _sweep(self) -> None:
        cutoff = time.monotonic() - self.vehicle_timeout_s
        with self._lock:
            silent = [v for v, a in self._actors.items() if a.last_seen < cutoff and not a.busy]
        for vehicle in silent:
            self.drop(vehicle, f"silent for {self.vehicle_timeout_s:g} s")

    # -- lifecycle -----------------------------------------------------------------------

    def _declare(self) -> None:
        session, site = self.session, self.site
        for pattern, model in _MAP_PATTERNS:
            self._declared.add(
                session.declare_subscriber(
                    pattern.wildcard(site=site), self._map_callback(pattern, model)
                )
            )
        self._declared.add(
            session.liveliness().declare_subscriber(
                keys.ALIVE_SERVICE.wildcard(site=site, service=ACTIVEMAP_SERVICE),
                self._on_map_alive,
                history=True,
            )
        )
        self._fetch_map()
        vehicles = self._declared.add(
            session.declare_subscriber(
                keys.vehicle_all(site), zenoh.handlers.RingChannel(INTAKE_CAPACITY)
            )
        )
        intake = threading.Thread(
            target=self._intake, args=(vehicles.handler,), name="advisory-intake", daemon=True
        )
        intake.start()
        self._threads.append(intake)
        self._declared.add(
            session.liveliness().declare_subscriber(
                keys.ALIVE_VEHICLE.wildcard(site=site), self._on_liveliness
            )
        )
        self._declared.add(declare_stats_queryable(session, site, self.counters))
        self._declared.add(declare_alive(session, site, SERVICE, self.instance))

    async def run(self, stop: asyncio.Event) -> None:
        """Serve until `stop` is set; then stop the workers and undeclare everything."""
        self._threads = [
            threading.Thread(target=self._work, name=f"advisory-worker-{k}", daemon=True)
            for k in range(self.workers)
        ]
        for thread in self._threads:
            thread.start()
        try:
            await asyncio.to_thread(self._declare)
            self.ready.set()
            log.info(
                "advisory %s serving site %s (mode %s, shard %s, %d worker(s)); map %s",
                self.instance,
                self.site,
                self.config.mode,
                self.shard,
                self.workers,
                "received" if self.site_map.ready else "not yet received",
            )
            sweep_every = min(1.0, self.vehicle_timeout_s / 2)
            while not stop.is_set():
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), sweep_every)
                self._sweep()
                if not self.site_map.ready and not stop.is_set():
                    await asyncio.to_thread(self._refetch)
        finally:
            self._declared.close()  # closes the intake's channel: it returns
            for _ in range(self.workers):
                self._queue.put(None)
            for thread in self._threads:
                thread.join(5.0)
            log.info("advisory %s stopped", self.instance)


def _optimizer_factory(mode: str) -> Callable[[str], Optimizer] | None:
    """Per-vehicle optimizers for mode `nmpc` (None for `mtla`); CasADi loads only then."""
    if mode != "nmpc":
        return None
    from services.advisory.engine_nmpc import nmpc_optimizer_factory  # noqa: PLC0415

    return nmpc_optimizer_factory()
