"""Key expressions of the tla-edge key space, version 1 (KEYSPACE.md).

Every key the product uses is one `KeyPattern` below; nothing else in the code base spells a key.
A pattern knows its template, its payload model name, who writes and reads it and how it is used,
which is also what the AsyncAPI export (`services.contract.asyncapi`) is generated from.

    >>> VEHICLE_GPS.key(site="demo", vehicle="ego")
    'tla/demo/vehicle/ego/gps'
    >>> VEHICLE_GPS.wildcard(site="demo")
    'tla/demo/vehicle/*/gps'
    >>> VEHICLE_GPS.parse("tla/demo/vehicle/ego/gps")
    {'site': 'demo', 'vehicle': 'ego'}
"""

import re
from dataclasses import dataclass, field

from services.contract.ids import InvalidIdError, check_id

PREFIX = "tla"
DEFAULT_SITE = "demo"
_PLACEHOLDER = re.compile(r"\{([a-z]+)\}")


@dataclass(frozen=True)
class KeyPattern:
    """One key expression of the key space, e.g. ``tla/{site}/vehicle/{vehicle}/gps``."""

    name: str
    template: str
    payload: str | None
    writers: tuple[str, ...]
    readers: tuple[str, ...]
    kind: str
    description: str
    placeholders: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "placeholders", tuple(_PLACEHOLDER.findall(self.template)))

    def key(self, **ids: str) -> str:
        """The concrete key for the given ids; every placeholder must be given a valid id."""
        missing = [p for p in self.placeholders if p not in ids]
        extra = [k for k in ids if k not in self.placeholders]
        if missing or extra:
            raise TypeError(f"{self.name}: expected ids {self.placeholders}, got {tuple(ids)}")
        return self._fill({k: check_id(v, f"{k} id") for k, v in ids.items()})

    def wildcard(self, **ids: str) -> str:
        """The key expression matching every key of this pattern with the given ids fixed.

        Placeholders not given become `*` (one chunk).
        """
        extra = [k for k in ids if k not in self.placeholders]
        if extra:
            raise TypeError(f"{self.name}: unknown ids {extra}; expected {self.placeholders}")
        filled = {p: check_id(ids[p], f"{p} id") if p in ids else "*" for p in self.placeholders}
        return self._fill(filled)

    def parse(self, key: str) -> dict[str, str]:
        """The ids in a concrete key of this pattern; raises `InvalidIdError` if it is not one."""
        chunks = str(key).split("/")
        parts = self.template.split("/")
        if len(chunks) != len(parts):
            raise InvalidIdError(f"key {key!r} does not match {self.template}")
        ids: dict[str, str] = {}
        for chunk, part in zip(chunks, parts, strict=True):
            m = _PLACEHOLDER.fullmatch(part)
            if m:
                ids[m.group(1)] = check_id(chunk, f"{m.group(1)} id in key {key!r}")
            elif chunk != part:
                raise InvalidIdError(f"key {key!r} does not match {self.template}")
        return ids

    def matches(self, key: str) -> bool:
        """Whether `key` is a concrete key of this pattern."""
        try:
            self.parse(key)
        except InvalidIdError:
            return False
        return True

    def _fill(self, ids: dict[str, str]) -> str:
        return _PLACEHOLDER.sub(lambda m: ids[m.group(1)], self.template)


SPAT_INGEST = KeyPattern(
    "spat-ingest",
    "tla/{site}/ingest/spat/{signal}",
    "SpatUpdate",
    ("signal controllers", "gateways", "simulator"),
    ("activemap",),
    "put",
    "Signal phase and timing from a controller (J2735/ETSI MovementEvent semantics).",
)
LIMIT_INGEST = KeyPattern(
    "limit-ingest",
    "tla/{site}/ingest/limit/{road}",
    "SpeedLimitUpdate",
    ("operators",),
    ("activemap",),
    "put",
    "Dynamic speed-limit zones for a road (road works, weather); an empty list clears them.",
)
MAP_ROAD = KeyPattern(
    "map-road",
    "tla/{site}/map/road/{road}",
    "Road",
    ("activemap",),
    ("advisory", "hmi"),
    "put on change; queryable",
    "Static road data with the dynamic speed limits applied.",
)
MAP_SIGNAL = KeyPattern(
    "map-signal",
    "tla/{site}/map/signal/{signal}",
    "SignalState",
    ("activemap",),
    ("advisory", "hmi"),
    "put on change; queryable",
    "Validated SPaT of one signal, future phases filled in from a fixed-time plan.",
)
MAP_FRICTION = KeyPattern(
    "map-friction",
    "tla/{site}/map/friction/{road}",
    "FrictionProfile",
    ("activemap",),
    ("advisory", "hmi"),
    "put on change; queryable",
    "Tyre-road friction per road cell, aggregated from smart-tyre reports.",
)
VEHICLE_CAN = KeyPattern(
    "vehicle-can",
    "tla/{site}/vehicle/{vehicle}/can",
    "CanSample",
    ("vehicle",),
    ("advisory", "hmi"),
    "put, 10-100 Hz",
    "Vehicle CAN-bus sample: speed, and optionally acceleration and motor torque/speed.",
)
VEHICLE_GPS = KeyPattern(
    "vehicle-gps",
    "tla/{site}/vehicle/{vehicle}/gps",
    "GpsSample",
    ("vehicle",),
    ("advisory", "hmi"),
    "put, 10 Hz; triggers an advisory",
    "GNSS fix of the vehicle front.",
)
VEHICLE_TYRE = KeyPattern(
    "vehicle-tyre",
    "tla/{site}/vehicle/{vehicle}/tyre",
    "TyreSample",
    ("vehicle",),
    ("activemap",),
    "put",
    "Smart-tyre estimate of the available friction at a position.",
)
VEHICLE_ADVISORY = KeyPattern(
    "vehicle-advisory",
    "tla/{site}/vehicle/{vehicle}/advisory",
    "Advisory",
    ("advisory",),
    ("vehicle", "hmi"),
    "put, one per GPS sample",
    "The advice for one GPS sample: warning, reference speed and acceleration, targets.",
)
ALIVE_SERVICE = KeyPattern(
    "alive-service",
    "tla/{site}/alive/{service}/{instance}",
    None,
    ("every service",),
    ("operators", "tests"),
    "liveliness token",
    "Present while a service instance runs.",
)
ALIVE_VEHICLE = KeyPattern(
    "alive-vehicle",
    "tla/{site}/alive/vehicle/{vehicle}",
    None,
    ("vehicle",),
    ("advisory",),
    "liveliness token",
    "Present while a vehicle is connected; the advisory service drops its actor when it goes.",
)
STATS = KeyPattern(
    "stats",
    "tla/{site}/stats/{service}/{instance}",
    "ServiceStats",
    ("every service",),
    ("operators", "hmi", "tests"),
    "queryable",
    "Counters of a service instance: messages accepted and rejected per key and reason.",
)

ALL_PATTERNS: tuple[KeyPattern, ...] = (
    SPAT_INGEST,
    LIMIT_INGEST,
    MAP_ROAD,
    MAP_SIGNAL,
    MAP_FRICTION,
    VEHICLE_CAN,
    VEHICLE_GPS,
    VEHICLE_TYRE,
    VEHICLE_ADVISORY,
    ALIVE_SERVICE,
    ALIVE_VEHICLE,
    STATS,
)


def site_root(site: str) -> str:
    """`tla/{site}/**`: everything of one site."""
    return f"{PREFIX}/{check_id(site, 'site id')}/**"


def map_all(site: str) -> str:
    """`tla/{site}/map/**`: a `get` on it returns the whole current map."""
    return f"{PREFIX}/{check_id(site, 'site id')}/map/**"


def vehicle_all(site: str) -> str:
    """`tla/{site}/vehicle/*/*`: every vehicle topic (gps, can, tyre, advisory) of the site."""
    return f"{PREFIX}/{check_id(site, 'site id')}/vehicle/*/*"


def alive_all(site: str) -> str:
    """`tla/{site}/alive/**`: every liveliness token of the site."""
    return f"{PREFIX}/{check_id(site, 'site id')}/alive/**"


def stats_all(site: str) -> str:
    """`tla/{site}/stats/**`: the counters of every service instance of the site."""
    return f"{PREFIX}/{check_id(site, 'site id')}/stats/**"


def pattern_of(key: str) -> KeyPattern | None:
    """The pattern a concrete key belongs to, or None if it is not one of ours.

    Vehicle liveliness (`alive/vehicle/{v}`) is tried before service liveliness, which it
    would otherwise also match.
    """
    for pattern in (ALIVE_VEHICLE, *[p for p in ALL_PATTERNS if p is not ALIVE_VEHICLE]):
        if pattern.matches(key):
            return pattern
    return None
