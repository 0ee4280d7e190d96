"""Counters of accepted and rejected messages, per key pattern and reason (thread-safe).

Every service keeps one `Counters`: its Zenoh callbacks call `accept(pattern)` or
`reject(pattern, reason, detail)`; `snapshot()` returns them as the contract's `ServiceStats`,
which the service answers on `tla/{site}/stats/{service}/{instance}` (see
`services.common.zenoh_io.declare_stats_queryable`).

No log floods: a rejection is logged (WARNING) the first time its (pattern, reason) occurs and
then at most once per `log_interval_s` (monotonic clock); that line carries the latest detail
and how many rejections of that kind were not logged since the previous line. The counters
always hold the exact numbers.
"""

import logging
import threading
import time
from collections import defaultdict
from collections.abc import Callable

from services.contract import ServiceStats

DEFAULT_LOG_INTERVAL_S = 10.0
"""Least time between two log lines for one (pattern, reason), s."""


class Counters:
    """Accepted and rejected message counts of one service instance."""

    def __init__(
        self,
        service: str,
        instance: str,
        *,
        log_interval_s: float = DEFAULT_LOG_INTERVAL_S,
        logger: logging.Logger | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.service = service
        self.instance = instance
        self.log_interval_s = log_interval_s
        self._log = logger or logging.getLogger(f"tla.{service}")
        self._monotonic = monotonic
        self._lock = threading.Lock()
        self._accepted: dict[str, int] = defaultdict(int)
        self._rejected: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self._last_log: dict[tuple[str, str], float] = {}
        self._unlogged: dict[tuple[str, str], int] = defaultdict(int)

    def accept(self, pattern: str, n: int = 1) -> None:
        """Count `n` accepted messages on key pattern `pattern` (its `KeyPattern.name`)."""
        with self._lock:
            self._accepted[pattern] += n

    def reject(self, pattern: str, reason: str, detail: str = "") -> None:
        """Count one rejected message and log it unless that kind was logged recently."""
        kind = (pattern, reason)
        now = self._monotonic()
        with self._lock:
            self._rejected[pattern][reason] += 1
            last = self._last_log.get(kind)
            if last is not None and now - last < self.log_interval_s:
                self._unlogged[kind] += 1
                return
            self._last_log[kind] = now
            unlogged = self._unlogged.pop(kind, 0)
        self._log.warning(
            "rejected a message on %s (%s): %s%s",
            pattern,
            reason,
            detail or "no detail",
            f" [{unlogged} more of this kind since the last report]" if unlogged else "",
        )

    def accepted(self, pattern: str) -> int:
        """Messages accepted so far on `pattern`."""
        with self._lock:
            return self._accepted.get(pattern, 0)

    def rejected(self, pattern: str, reason: str | None = None) -> int:
        """Messages rejected so far on `pattern`, for one `reason` or all."""
        with self._lock:
            by_reason = self._rejected.get(pattern, {})
            return sum(by_reason.values()) if reason is None else by_reason.get(reason, 0)

    def snapshot(self) -> ServiceStats:
        """The counters as `ServiceStats`, stamped with the wall-clock time (the contract's)."""
        with self._lock:
            accepted = dict(self._accepted)
            rejected = {p: dict(r) for p, r in self._rejected.items()}
        return ServiceStats(
            service=self.service,
            instance=self.instance,
            timestamp=time.time(),
            accepted=accepted,
            rejected=rejected,
        )
