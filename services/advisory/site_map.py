"""The advisory service's copy of the active map, and the corridors derived from it.

The map arrives from the active map as `Road`, `SignalState` and `FrictionProfile` messages (an
initial `get` on `tla/{site}/map/**`, then subscriptions). `SiteMap` holds the newest of each,
thread-safely, and derives per road a `Corridor` for the MTLA and a map matcher for the
Localization block. Derived objects are rebuilt lazily, only after a change.

Staleness, judged at each decision against the sample's time (never the wall clock): a signal is
stale when the active map says so, or when its `SignalState.timestamp` (the SPaT it comes from)
is more than `spat_timeout_s` older than the sample — the active map may have died, and a
signal without news cannot be trusted. The corridor is then built with that signal marked
stale, so the MTLA plans no pass through it (reason `stale-spat` when it is the first ahead).
"""

import threading
from dataclasses import dataclass, field

from services.advisory.corridor import Corridor
from services.contract import FrictionProfile, Road, SignalState
from services.geometry import MapMatcher, RoadGeometry

DEFAULT_SPAT_TIMEOUT_S = 5.0
"""A signal whose SPaT is older than this, relative to the sample, is stale (s)."""


@dataclass
class _Derived:
    version: int
    matcher: MapMatcher
    corridors: dict[tuple[str, frozenset[str]], Corridor] = field(default_factory=dict)


class SiteMap:
    """The newest roads, signals and friction profiles of one site (thread-safe)."""

    def __init__(self, spat_timeout_s: float = DEFAULT_SPAT_TIMEOUT_S) -> None:
        self.spat_timeout_s = spat_timeout_s
        self._lock = threading.Lock()
        self._roads: dict[str, Road] = {}
        self._signals: dict[str, SignalState] = {}
        self._friction: dict[str, FrictionProfile] = {}
        self._version = 0
        self._derived: _Derived | None = None

    def update(self, message: Road | SignalState | FrictionProfile) -> None:
        """Take one map message (newer SignalStates replace older ones; older are ignored)."""
        with self._lock:
            if isinstance(message, Road):
                self._roads[message.road_id] = message
            elif isinstance(message, SignalState):
                old = self._signals.get(message.signal_id)
                if old is not None and _older(message, old):
                    return
                self._signals[message.signal_id] = message
            else:
                self._friction[message.road_id] = message
            self._version += 1

    @property
    def ready(self) -> bool:
        """Whether at least one road is known."""
        with self._lock:
            return bool(self._roads)

    def road(self, road_id: str) -> Road | None:
        """The road with this id, if known."""
        with self._lock:
            return self._roads.get(road_id)

    def signal(self, signal_id: str) -> SignalState | None:
        """The newest state of this signal, as received (not marked stale), if known."""
        with self._lock:
            return self._signals.get(signal_id)

    def matcher(self) -> MapMatcher:
        """A map matcher over every known road."""
        return self._current().matcher

    def corridor(self, road_id: str, t_s: float) -> Corridor | None:
        """The corridor of `road_id` for a sample at `t_s`, stale signals marked (see module)."""
        derived = self._current()
        with self._lock:
            road = self._roads.get(road_id)
            if road is None:
                return None
            states = [s for s in self._signals.values() if s.road_id == road_id]
            friction = self._friction.get(road_id)
        stale = frozenset(s.signal_id for s in states if self._is_stale(s, t_s))
        cache_key = (road_id, stale)
        cached = derived.corridors.get(cache_key)
        if cached is not None:
            return cached
        marked = [
            s.model_copy(update={"stale": True}) if s.signal_id in stale else s for s in states
        ]
        corridor = Corridor.from_map(road, marked, friction)
        derived.corridors[cache_key] = corridor
        return corridor

    def _is_stale(self, state: SignalState, t_s: float) -> bool:
        if state.stale or state.timestamp is None:
            return True
        return t_s - state.timestamp > self.spat_timeout_s

    def _current(self) -> _Derived:
        with self._lock:
            derived = self._derived
            if derived is not None and derived.version == self._version:
                return derived
            version = self._version
            roads = list(self._roads.values())
        matcher = MapMatcher(RoadGeometry.from_road(r) for r in roads)
        fresh = _Derived(version, matcher)
        with self._lock:
            if self._version == version:
                self._derived = fresh
        return fresh


def _older(new: SignalState, old: SignalState) -> bool:
    if new.timestamp is None:
        return old.timestamp is not None
    return old.timestamp is not None and new.timestamp < old.timestamp
