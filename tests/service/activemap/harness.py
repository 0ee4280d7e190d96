"""Helpers of the active map's service tests: the client session and a running map."""

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import zenoh

from services.activemap.service import ActiveMapService
from services.activemap.store import MapStore
from services.common.runner import BackgroundService
from services.contract import MODELS_BY_NAME, ServiceStats, decode, keys
from services.contract.models import Contract
from tests.support.waiting import wait_matching

M = TypeVar("M", bound=Contract)

SITE = "demo"
INSTANCE = "test"
TIMEOUT_S = 5.0


@dataclass
class Client:
    """The test's own Zenoh session, watching everything the map publishes."""

    session: zenoh.Session
    endpoint: str
    published: "queue.Queue[zenoh.Sample]" = field(default_factory=queue.Queue)

    def get(self, selector: str, model: type[M]) -> dict[str, M]:
        """Replies of a get, decoded, by key."""
        out: dict[str, M] = {}
        for reply in self.session.get(selector, timeout=TIMEOUT_S):
            assert reply.ok is not None, reply.err.payload.to_string() if reply.err else ""
            s = reply.ok
            out[str(s.key_expr)] = decode(model, s.payload.to_bytes(), str(s.encoding))
        return out

    def get_any(self, selector: str) -> dict[str, Contract]:
        """Replies of a get, each decoded as the model of its key's pattern."""
        out: dict[str, Contract] = {}
        for reply in self.session.get(selector, timeout=TIMEOUT_S):
            assert reply.ok is not None
            s = reply.ok
            key = str(s.key_expr)
            pattern = keys.pattern_of(key)
            assert pattern is not None and pattern.payload is not None, key
            model = MODELS_BY_NAME[pattern.payload]
            out[key] = decode(model, s.payload.to_bytes(), str(s.encoding))
        return out

    def stats(self) -> ServiceStats:
        key = keys.STATS.key(site=SITE, service="activemap", instance=INSTANCE)
        return self.get(key, ServiceStats)[key]

    def next_published(
        self, key: str, model: type[M], check: Callable[[M], bool] = lambda m: True
    ) -> M:
        """The next publication on `key` that passes `check` (others are skipped)."""
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no matching publication on {key}")
            try:
                s = self.published.get(timeout=left)
            except queue.Empty:
                continue
            if str(s.key_expr) == key:
                message = decode(model, s.payload.to_bytes(), str(s.encoding))
                if check(message):
                    return message

    def drain(self) -> None:
        while not self.published.empty():
            self.published.get_nowait()

    def wait_matching(self, key: str) -> None:
        wait_matching(self.session, key, TIMEOUT_S)


@dataclass
class RunningMap:
    service: ActiveMapService
    runner: BackgroundService
    session: zenoh.Session
    store: MapStore

    def stop(self) -> None:
        try:
            self.runner.stop()
        finally:
            self.session.close()
            self.store.close()
