"""The HMI's shared objects: its state, counters, change notifier and WebSocket client counts.

One `Hub` per app. Everything in it is touched from the app's asyncio loop only (Zenoh's
threads reach it through `AsyncBridge`); `Counters` is thread-safe on its own.
"""

import time
from collections import Counter
from collections.abc import Callable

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

    def site_view(self) -> SiteView:
        """The operator snapshot now."""
        return self.state.site_view(self.clock(), self.counters.snapshot())

    def vehicle_page(self, vehicle_id: str) -> VehiclePage:
        """A driver snapshot now."""
        return self.state.vehicle_page(vehicle_id, self.clock())
