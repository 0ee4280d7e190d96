"""`Throttle`: at most one action per key every `min_interval_s` (monotonic clock), the last
request deferred rather than lost.

Used to rate-limit publications that may change often (a friction profile under a stream of
tyre reports). This guards network and CPU, so it runs on the monotonic clock of the process,
not on message times.
"""

import time
from collections.abc import Callable, Hashable


class Throttle:
    """Tracks, per key, when the action last ran and whether a request is waiting."""

    def __init__(
        self, min_interval_s: float, monotonic: Callable[[], float] = time.monotonic
    ) -> None:
        if min_interval_s < 0:
            raise ValueError(f"min_interval_s must be >= 0, got {min_interval_s}")
        self.min_interval_s = min_interval_s
        self._monotonic = monotonic
        self._last: dict[Hashable, float] = {}
        self._pending: set[Hashable] = set()

    def request(self, key: Hashable) -> bool:
        """Ask to run the action for `key` now: True if allowed (and recorded as run),
        False if it ran too recently (the request then waits for `due`)."""
        now = self._monotonic()
        last = self._last.get(key)
        if last is None or now - last >= self.min_interval_s:
            self._last[key] = now
            self._pending.discard(key)
            return True
        self._pending.add(key)
        return False

    def due(self) -> list[Hashable]:
        """Waiting keys whose interval has passed; they are recorded as run."""
        now = self._monotonic()
        ready = [k for k in self._pending if now - self._last.get(k, -1e300) >= self.min_interval_s]
        for key in ready:
            self._pending.discard(key)
            self._last[key] = now
        return ready

    @property
    def pending(self) -> frozenset[Hashable]:
        """Keys with a request waiting."""
        return frozenset(self._pending)
