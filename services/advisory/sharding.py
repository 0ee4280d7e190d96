"""`--shard k/N`: which vehicles an advisory replica serves.

A vehicle belongs to shard ``crc32(vehicle_id) mod N`` (CRC-32 of the UTF-8 id: stable across
processes, hosts and Python versions, unlike `hash()`), so N replicas with shards 0/N .. N-1/N
together serve every vehicle exactly once without talking to each other.
"""

import zlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Shard:
    """Shard `index` of `count` (0 <= index < count)."""

    index: int = 0
    count: int = 1

    def __post_init__(self) -> None:
        if self.count < 1 or not 0 <= self.index < self.count:
            raise ValueError(f"shard {self.index}/{self.count}: need 0 <= k < N and N >= 1")

    @classmethod
    def parse(cls, text: str) -> "Shard":
        """`"k/N"` as a Shard; ValueError naming the problem otherwise."""
        k, sep, n = text.partition("/")
        if not sep or not k.strip().isdigit() or not n.strip().isdigit():
            raise ValueError(f"shard {text!r} must look like k/N, e.g. 0/2")
        return cls(int(k), int(n))

    def owns(self, vehicle_id: str) -> bool:
        """Whether this shard serves `vehicle_id`."""
        return self.count == 1 or zlib.crc32(vehicle_id.encode("utf-8")) % self.count == self.index

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"
