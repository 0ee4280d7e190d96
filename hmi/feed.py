"""The HMI's Zenoh adapter: subscribe the site's key space and feed the state core.

Declares, on the given session:
- subscribers on `map/road/*`, `map/signal/*`, `map/friction/*` (together `map/**`) and
  `vehicle/*/gps|can|advisory`, decoding each sample with the contract codec
  (`services.common.zenoh_io.declare_model_subscriber`): a malformed message is dropped and
  counted under its key pattern and reason, the last good state stays;
- a liveliness subscriber on `alive/**` (with history: tokens already present are reported);
- this HMI's own liveliness token `alive/hmi/{instance}` and its stats queryable;
- a poll thread that every `stats_period_s` gets `stats/**` (each service's `ServiceStats`:
  its rejected-message counters) and, while no road is known, `map/**` (the active map's
  queryable answers the whole current map).

Every decoded message reaches the state on the app's asyncio loop (`AsyncBridge`), followed
by `Changes.changed()` which wakes the WebSocket senders.
"""

import asyncio
import logging
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from hmi.hub import SERVICE, Hub
from services.common.rejects import MessageError
from services.common.zenoh_io import (
    AsyncBridge,
    Declared,
    declare_alive,
    declare_model_subscriber,
    declare_stats_queryable,
    decode_sample,
    run_handler,
)
from services.contract import (
    Advisory,
    CanSample,
    FrictionProfile,
    GpsSample,
    Road,
    ServiceStats,
    SignalState,
    keys,
)
from services.contract.keys import KeyPattern
from services.contract.models import Contract

log = logging.getLogger(__name__)

Ingest = Callable[[Any, float, bool], None]
"""Hands a decoded message, its local receive time (s) and whether it came from a put."""

GET_TIMEOUT_S = 1.0
"""How long one stats or map get waits for replies, s."""


class HmiFeed:
    """Zenoh subscriptions and polls for one `Hub`; `start()` once, `close()` once."""

    def __init__(self, session: zenoh.Session, hub: Hub, loop: asyncio.AbstractEventLoop) -> None:
        self.session = session
        self.hub = hub
        self.site = hub.settings.site
        self.bridge = AsyncBridge(loop)
        self._declared = Declared()
        self._stop = threading.Event()
        self._poller: threading.Thread | None = None
        st = hub.state
        # (pattern, model, ingest(message, local time, live)) for every subscribed key.
        self._routes: dict[str, tuple[KeyPattern, type[Contract], Ingest]] = {
            keys.MAP_ROAD.name: (keys.MAP_ROAD, Road, lambda m, now, live: st.on_road(m, now)),
            keys.MAP_SIGNAL.name: (
                keys.MAP_SIGNAL,
                SignalState,
                lambda m, now, live: st.on_signal(m, now, live=live),
            ),
            keys.MAP_FRICTION.name: (
                keys.MAP_FRICTION,
                FrictionProfile,
                lambda m, now, live: st.on_friction(m, now),
            ),
            keys.VEHICLE_GPS.name: (
                keys.VEHICLE_GPS,
                GpsSample,
                lambda m, now, live: st.on_gps(m, now, live=live),
            ),
            keys.VEHICLE_CAN.name: (
                keys.VEHICLE_CAN,
                CanSample,
                lambda m, now, live: st.on_can(m, now, live=live),
            ),
            keys.VEHICLE_ADVISORY.name: (
                keys.VEHICLE_ADVISORY,
                Advisory,
                lambda m, now, live: st.on_advisory(m, now, live=live),
            ),
        }

    def _handler(self, pattern_name: str, live: bool) -> Callable[[Any], None]:
        _, _, ingest = self._routes[pattern_name]

        def handle(message: Any) -> None:
            ingest(message, self.hub.clock(), live)
            self.hub.changes.changed()

        return handle

    def start(self) -> None:
        """Declare everything and start the poll thread."""
        counters = self.hub.counters
        for name, (pattern, model, _) in self._routes.items():
            self._declared.add(
                declare_model_subscriber(
                    self.session,
                    pattern.wildcard(site=self.site),
                    pattern,
                    model,
                    self._handler(name, live=True),
                    counters=counters,
                    bridge=self.bridge,
                )
            )
        self._declared.add(
            self.session.liveliness().declare_subscriber(
                keys.alive_all(self.site), self._on_alive, history=True
            )
        )
        self._declared.add(declare_stats_queryable(self.session, self.site, counters))
        self._declared.add(
            declare_alive(self.session, self.site, SERVICE, self.hub.settings.instance)
        )
        self._poller = threading.Thread(target=self._poll, name="hmi-poll", daemon=True)
        self._poller.start()
        self.hub.feed_running = True

    def close(self) -> None:
        """Stop polling and undeclare everything (the session stays open)."""
        self.hub.feed_running = False
        self._stop.set()
        if self._poller is not None:
            self._poller.join(timeout=GET_TIMEOUT_S + 2.0)
        self._declared.close()

    # ---- Zenoh threads ------------------------------------------------------------------

    def _on_alive(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        present = sample.kind == zenoh.SampleKind.PUT
        self.bridge.call(self._apply_alive, key, present)

    def _apply_alive(self, key: str, present: bool) -> None:
        if self.hub.state.on_alive(key, present, self.hub.clock()):
            self.hub.changes.changed()

    def _poll(self) -> None:
        period = self.hub.settings.stats_period_s
        while not self._stop.is_set():
            try:
                self._get_stats()
                if not self.hub.state.roads:
                    self._get_map()
            except zenoh.ZError as exc:
                log.warning("polling the key space failed: %s", exc)
            self._stop.wait(period)

    def _get_stats(self) -> None:
        for reply in self.session.get(keys.stats_all(self.site), timeout=GET_TIMEOUT_S):
            if self._stop.is_set():
                return
            sample = reply.ok
            if sample is None:
                continue
            try:
                stats = decode_sample(sample, keys.STATS, ServiceStats)
            except MessageError as exc:
                self.hub.counters.reject(keys.STATS.name, exc.reason, str(exc))
                continue
            self.bridge.call(self._apply_stats, stats)

    def _apply_stats(self, stats: ServiceStats) -> None:
        self.hub.state.on_stats(stats, self.hub.clock())
        self.hub.changes.changed()

    def _get_map(self) -> None:
        counters = self.hub.counters
        for reply in self.session.get(keys.map_all(self.site), timeout=GET_TIMEOUT_S):
            sample = reply.ok
            if sample is None:
                continue
            key = str(sample.key_expr)
            pattern = keys.pattern_of(key)
            if pattern is None or pattern.name not in self._routes:
                counters.reject("map", "bad-key", f"{key}: not a map key")
                continue
            _, model, _ = self._routes[pattern.name]
            try:
                message = decode_sample(sample, pattern, model)
            except MessageError as exc:
                counters.reject(pattern.name, exc.reason, str(exc))
                continue
            self.bridge.call(
                run_handler,
                self._handler(pattern.name, live=False),
                message,
                counters,
                pattern.name,
                key,
            )
