"""The vehicle↔edge link of a scenario run: one-way latency and loss (scenario `network`).

In process, a message sent at time t is delivered at t + latency unless it is lost (each message
independently with probability `loss`, drawn from the link's own seeded generator). Latency is
constant, so delivery keeps the sending order.
"""

from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


@dataclass
class LinkStats:
    """Counters of one direction of the link."""

    sent: int = 0
    lost: int = 0
    delivered: int = 0


class Link(Generic[T]):
    """One direction (vehicle→edge or edge→vehicle) with `latency_s` and loss probability."""

    def __init__(self, latency_s: float, loss: float, rng: np.random.Generator) -> None:
        if latency_s < 0.0 or not 0.0 <= loss < 1.0:
            raise ValueError(f"bad link: latency_s={latency_s}, loss={loss}")
        self.latency_s = latency_s
        self.loss = loss
        self._rng = rng
        self._queue: deque[tuple[float, T]] = deque()
        self.stats = LinkStats()

    def send(self, t_s: float, item: T) -> bool:
        """Send `item` at time `t_s`; False if the link lost it."""
        self.stats.sent += 1
        if self.loss > 0.0 and float(self._rng.random()) < self.loss:
            self.stats.lost += 1
            return False
        self._queue.append((t_s + self.latency_s, item))
        return True

    def receive(self, t_s: float) -> list[tuple[float, T]]:
        """Every (arrival time, item) that has arrived by `t_s`, in arrival order."""
        out: list[tuple[float, T]] = []
        while self._queue and self._queue[0][0] <= t_s + 1e-9:
            out.append(self._queue.popleft())
        self.stats.delivered += len(out)
        return out
