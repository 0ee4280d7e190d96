"""The MTLA's view of one road: stop lines with their timing, speed limits and friction.

`Corridor.from_map` converts the contract models (pydantic) into plain tuples and floats once,
so that each decision (10 Hz per vehicle) touches no pydantic object.

Choices (documented and tested):
- signal states of other roads are ignored; a stop line listed in `Road.signals` without a state
  gets a stale placeholder (no SPaT = unknown: no plan goes through it, issue (e));
- the speed limit over a stretch is the lowest `Road.limit_at` over it (segments as listed,
  gaps and the outside of the road as `Road.limit_at` treats them);
- friction over a stretch is the lowest `FrictionProfile.mu_at` over it; with no profile every
  point has `DEFAULT_MU` (0.9, dry asphalt).
"""

import math
from bisect import bisect_right
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from services.advisory.windows import LightTiming, compile_timing
from services.contract import FrictionProfile, Road, SignalState
from services.contract.scenario import DEFAULT_MU

INF = math.inf


@dataclass(frozen=True, slots=True)
class Piecewise:
    """A piecewise-constant function of s over the whole line: value ``values[k]`` on
    ``[starts[k], starts[k + 1])``; ``starts[0]`` is -inf."""

    starts: tuple[float, ...]
    values: tuple[float, ...]

    @classmethod
    def sample(cls, boundaries: Iterable[float], at: Callable[[float], float]) -> "Piecewise":
        """Build from breakpoints, taking each piece's value at a point inside it."""
        pts = sorted({b for b in boundaries if math.isfinite(b)})
        if not pts:
            return cls((-INF,), (at(0.0),))
        starts: list[float] = [-INF]
        values: list[float] = [at(pts[0] - 1.0)]
        for k, p in enumerate(pts):
            nxt = pts[k + 1] if k + 1 < len(pts) else p + 2.0
            val = at(0.5 * (p + nxt))
            if val != values[-1]:
                starts.append(p)
                values.append(val)
        return cls(tuple(starts), tuple(values))

    def min_over(self, a: float, b: float) -> float:
        """Lowest value over ``[a, b)`` (over the point a when b <= a)."""
        starts, values = self.starts, self.values
        k = bisect_right(starts, a) - 1
        best = values[k]
        k += 1
        n = len(starts)
        while k < n and starts[k] < b:
            best = min(best, values[k])
            k += 1
        return best


def limit_profile(road: Road) -> Piecewise:
    """The road's speed limit (m/s) as a `Piecewise` of s, following `Road.limit_at`."""
    bounds = [0.0, road.length_m]
    for seg in road.speed_limit:
        bounds += [seg.from_m, seg.to_m]
    return Piecewise.sample(bounds, road.limit_at)


def friction_profile(friction: FrictionProfile | None) -> Piecewise:
    """Friction coefficient along s as a `Piecewise`, following `FrictionProfile.mu_at`."""
    if friction is None:
        return Piecewise((-INF,), (DEFAULT_MU,))
    bounds: list[float] = []
    for cell in friction.cells:
        bounds += [cell.from_m, cell.from_m + friction.cell_m]
    return Piecewise.sample(bounds, friction.mu_at)


def _placeholder(road: Road, signal_id: str, s_m: float) -> SignalState:
    return SignalState(
        signal_id=signal_id,
        road_id=road.road_id,
        s_m=s_m,
        timestamp=None,
        received_at=None,
        stale=True,
        events=[],
        source="missing",
    )


@dataclass(frozen=True)
class Corridor:
    """One road with its signal states (sorted by stop line) and friction, precompiled."""

    road: Road
    signals: tuple[SignalState, ...]
    friction: FrictionProfile | None = None
    lights: tuple[LightTiming, ...] = field(init=False, repr=False, compare=False)
    light_s: tuple[float, ...] = field(init=False, repr=False, compare=False)
    limits: Piecewise = field(init=False, repr=False, compare=False)
    mu: Piecewise = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ordered = tuple(sorted(self.signals, key=lambda s: s.s_m))
        object.__setattr__(self, "signals", ordered)
        lights = tuple(compile_timing(s) for s in ordered)
        object.__setattr__(self, "lights", lights)
        object.__setattr__(self, "light_s", tuple(x.s_m for x in lights))
        object.__setattr__(self, "limits", limit_profile(self.road))
        object.__setattr__(self, "mu", friction_profile(self.friction))

    @classmethod
    def from_map(
        cls,
        road: Road,
        signals: Iterable[SignalState],
        friction: FrictionProfile | None = None,
    ) -> "Corridor":
        """Build from the active map's `Road`, `SignalState`s and `FrictionProfile`.

        States of other roads are dropped; stop lines of `road.signals` with no state get a
        stale placeholder; a friction profile of another road raises ValueError.
        """
        if friction is not None and friction.road_id != road.road_id:
            raise ValueError(
                f"friction profile is for road {friction.road_id!r}, not {road.road_id!r}"
            )
        mine = {s.signal_id: s for s in signals if s.road_id == road.road_id}
        for ref in road.signals:
            if ref.signal_id not in mine:
                mine[ref.signal_id] = _placeholder(road, ref.signal_id, ref.s_m)
        return cls(road=road, signals=tuple(mine.values()), friction=friction)
