"""The active map on Zenoh: a thin adapter around `core.ActiveMap`.

Subscribes (site `{site}`):
  `tla/{site}/ingest/spat/*` (SpatUpdate), `tla/{site}/ingest/limit/*` (SpeedLimitUpdate),
  `tla/{site}/vehicle/*/tyre` (TyreSample), and `tla/{site}/vehicle/*/gps` (GpsSample, only to
  advance the site clock that staleness is judged on).
Publishes:
  `tla/{site}/map/signal/{signal}` SignalState on every change (a new SPaT, a phase that
  ended, a signal turning stale), `tla/{site}/map/road/{road}` Road when its speed limits change
  (an update, a zone expiring), `tla/{site}/map/friction/{road}` FrictionProfile when tyre
  reports change it, at most once per `friction_interval_s` per road (default 0.5 s: <= 2 Hz).
  Everything is published once at start.
Answers:
  a get on `tla/{site}/map/**` (or any key expression inside it, e.g. `.../map/signal/*`) with
  the last published message of every key it matches, each on its own concrete key;
  `tla/{site}/stats/activemap/{instance}` with the `ServiceStats` counters (accepted messages
  per key pattern, rejected ones per pattern and reason).
Liveliness: `tla/{site}/alive/activemap/{instance}`, declared last, so its presence means the
subscribers and queryables are in place.

Zenoh callbacks decode and check messages in Zenoh's threads and hand them to the asyncio loop
(`AsyncBridge`), which alone touches the state; a timer on the loop (every `tick_s`) re-evaluates
staleness, phase ends and limit expiry, sends deferred friction profiles and persists changed
friction cells. The queryables read an immutable snapshot of the last publications.
"""

import asyncio
import contextlib
import logging
import sqlite3
import threading
from collections.abc import Callable
from typing import TypeVar

import zenoh

from services.activemap.core import ActiveMap
from services.activemap.store import MapStore
from services.common.counters import Counters
from services.common.throttle import Throttle
from services.common.zenoh_io import (
    AsyncBridge,
    Declared,
    Encoded,
    declare_alive,
    declare_model_subscriber,
    declare_replier,
    declare_stats_queryable,
    encoded,
)
from services.contract import GpsSample, SpatUpdate, SpeedLimitUpdate, TyreSample, keys
from services.contract.keys import KeyPattern
from services.contract.models import Contract

M = TypeVar("M", bound=Contract)

SERVICE = "activemap"
DEFAULT_TICK_S = 0.1
DEFAULT_FRICTION_INTERVAL_S = 0.5

log = logging.getLogger("tla.activemap")


class ActiveMapService:
    """Runs one `ActiveMap` on a Zenoh session; `run(stop)` serves until `stop` is set."""

    def __init__(
        self,
        session: zenoh.Session,
        core: ActiveMap,
        store: MapStore,
        *,
        site: str = keys.DEFAULT_SITE,
        instance: str,
        tick_s: float = DEFAULT_TICK_S,
        friction_interval_s: float = DEFAULT_FRICTION_INTERVAL_S,
        counters: Counters | None = None,
    ) -> None:
        self.session = session
        self.core = core
        self.store = store
        self.site = site
        self.instance = instance
        self.tick_s = tick_s
        self.counters = counters or Counters(SERVICE, instance)
        self.ready = threading.Event()
        """Set once every subscriber, queryable and the liveliness token are declared."""
        self._throttle = Throttle(friction_interval_s)
        self._declared = Declared()
        self._last: dict[str, Contract] = {}
        self._answers: dict[str, Encoded] = {}
        self._restore()

    # -- persistence ---------------------------------------------------------------------

    def _restore(self) -> None:
        roads = [self.core.limits.static[r] for r in self.core.road_ids]
        for road_id in self.store.save_roads(roads):
            log.warning(
                "road %s changed since the database was written: its friction and "
                "speed limits were dropped",
                road_id,
            )
        cells = self.store.load_cells(self.core.config.cell_m)
        for (road_id, cell), stats in cells.items():
            self.core.friction_map.load(road_id, cell, stats)
        for update in self.store.load_limits():
            self.core.limits.restore(update)
        if cells:
            log.info("restored %d friction cells from %s", len(cells), self.store.path)

    def _flush(self) -> None:
        dirty = self.core.friction_map.take_dirty()
        try:
            self.store.save_cells(dirty, self.core.config.cell_m)
        except sqlite3.Error:
            log.exception("could not save %d friction cells to %s", len(dirty), self.store.path)

    # -- publishing ----------------------------------------------------------------------

    def _publish(self, key: str, message: Contract, force: bool = False) -> None:
        if not force and self._last.get(key) == message:
            return
        enc = encoded(key, message)
        self._last[key] = message
        self._answers = {**self._answers, key: enc}  # copy on write: queryables read it
        self.session.put(enc[0], enc[1], encoding=enc[2])

    def _publish_friction(self, road_id: str, force: bool = False) -> None:
        key = keys.MAP_FRICTION.key(site=self.site, road=road_id)
        self._publish(key, self.core.friction(road_id), force)

    def _refresh(self, force: bool = False) -> None:
        """Publish every road and signal whose state differs from the last publication."""
        for road_id, road in self.core.roads().items():
            self._publish(keys.MAP_ROAD.key(site=self.site, road=road_id), road, force)
        for signal_id, state in self.core.signals().items():
            self._publish(keys.MAP_SIGNAL.key(site=self.site, signal=signal_id), state, force)

    def answers(self) -> list[Encoded]:
        """What a get on the map receives: the last publication of every map key."""
        return list(self._answers.values())

    # -- message handlers (on the loop) ---------------------------------------------------

    def _on_spat(self, update: SpatUpdate) -> None:
        self.core.on_spat(update)
        self._refresh()

    def _on_limit(self, update: SpeedLimitUpdate) -> None:
        self.core.on_limit(update)
        self._refresh()
        try:
            self.store.save_limit(update)
        except sqlite3.Error:
            log.exception("could not save the speed limits of %s", update.road_id)

    def _on_tyre(self, sample: TyreSample) -> None:
        road_id, _ = self.core.on_tyre(sample)
        if self._throttle.request(road_id):
            self._publish_friction(road_id)

    def _on_gps(self, sample: GpsSample) -> None:
        self.core.on_gps(sample)

    def _tick(self) -> None:
        self._refresh()
        for road_id in self._throttle.due():
            self._publish_friction(str(road_id))
        self._flush()

    # -- lifecycle -----------------------------------------------------------------------

    def _subscribe(
        self,
        pattern: KeyPattern,
        model: type[M],
        handler: Callable[[M], object],
        bridge: AsyncBridge,
    ) -> None:
        key_expr = pattern.wildcard(site=self.site)
        self._declared.add(
            declare_model_subscriber(
                self.session,
                key_expr,
                pattern,
                model,
                handler,
                counters=self.counters,
                bridge=bridge,
            )
        )

    def _declare(self, bridge: AsyncBridge) -> None:
        self._subscribe(keys.SPAT_INGEST, SpatUpdate, self._on_spat, bridge)
        self._subscribe(keys.LIMIT_INGEST, SpeedLimitUpdate, self._on_limit, bridge)
        self._subscribe(keys.VEHICLE_TYRE, TyreSample, self._on_tyre, bridge)
        self._subscribe(keys.VEHICLE_GPS, GpsSample, self._on_gps, bridge)
        site, session = self.site, self.session
        self._declared.add(declare_replier(session, keys.map_all(site), self.answers))
        self._declared.add(declare_stats_queryable(session, site, self.counters))
        self._declared.add(declare_alive(session, site, SERVICE, self.instance))

    async def run(self, stop: asyncio.Event) -> None:
        """Declare everything, publish the map, and serve until `stop` is set; then undeclare
        and persist what changed."""
        bridge = AsyncBridge(asyncio.get_running_loop())
        try:
            self._refresh(force=True)
            for road_id in self.core.road_ids:
                self._publish_friction(road_id, force=True)
            self._declare(bridge)
            self.ready.set()
            log.info(
                "active map %s serving site %s: roads %s, signals %s; stats on %s",
                self.instance,
                self.site,
                ", ".join(self.core.road_ids),
                ", ".join(self.core.signal_ids),
                keys.STATS.key(site=self.site, service=SERVICE, instance=self.instance),
            )
            while not stop.is_set():
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), self.tick_s)
                self._tick()
        finally:
            self._declared.close()
            self._flush()
            log.info("active map %s stopped", self.instance)
