"""The HMI's shared objects: its state, counters, change notifier and WebSocket client counts.

One `Hub` per app. Everything in it is touched from the app's asyncio loop only (Zenoh's
threads reach it through `AsyncBridge`); `Counters` is thread-safe on its own.
"""

import time
from collections import Counter
from collections.abc import Callable

import zenoh

from hmi.push import Changes
from hmi.settings import HmiSettings
from hmi.state import SiteState
from hmi.views import SiteView, VehiclePage
from services.common.counters import Counters

SERVICE = "hmi"
"""The service name in `alive/{service}/{instance}` and `stats/{service}/{instance}`."""


class Hub:
    """State, counters and push plumbing of one HMI instance."""

    def __init__(self, settings: HmiSettings, clock: Callable[[], float] = time.time) -> None:
        self.settings = settings
        self.clock = clock
        self.state = SiteState(
            settings.site,
            instance=settings.instance,
            stale_after_s=settings.stale_after_s,
            history_s=settings.history_s,
            forget_after_s=settings.forget_after_s,
            max_vehicles=settings.max_vehicles,
        )
        self.counters = Counters(SERVICE, settings.instance)
        self.changes = Changes()
        self.clients: Counter[str] = Counter()
        self.feed_running = False
        self.session: zenoh.Session | None = None
        self._site_json: tuple[int, float, str] | None = None

    def site_view(self) -> SiteView:
        """The operator snapshot now."""
        return self.state.site_view(self.clock(), self.counters.snapshot())

    def zenoh_links(self) -> int:
        """Peers and routers the session is connected to (0 without a session)."""
        if self.session is None:
            return 0
        info = self.session.info
        return len(list(info.peers_zid())) + len(list(info.routers_zid()))

    def site_json(self, max_age_s: float = 0.1) -> str:
        """The operator snapshot as JSON, shared by every /ws/site client: rebuilt when the
        state changed or the cached one is older than `max_age_s` (ages and clocks move)."""
        now = self.clock()
        cached = self._site_json
        if cached is not None and cached[0] == self.changes.version and now - cached[1] < max_age_s:
            return cached[2]
        text = self.site_view().model_dump_json()
        self._site_json = (self.changes.version, now, text)
        return text

    def vehicle_page(self, vehicle_id: str) -> VehiclePage:
        """A driver snapshot now."""
        return self.state.vehicle_page(vehicle_id, self.clock())
