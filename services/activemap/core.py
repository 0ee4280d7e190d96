"""The active map's state, without Zenoh: the site clock, SPaT table, friction cells and
speed limits over the static roads of a scenario.

Each `on_*` method takes one decoded message, raises `MessageError` if it cannot be accepted (the
state is then unchanged) and otherwise updates the state. `roads()`, `signals()` and
`friction()` give what the active map publishes, at the site clock (`clock.MessageClock`:
the newest timestamp of accepted SPaT updates and vehicle samples, tyre reports and GPS fixes).
"""

from dataclasses import dataclass

from services.activemap.clock import DEFAULT_MAX_AHEAD_S, MessageClock
from services.activemap.friction import (
    DEFAULT_CELL_M,
    DEFAULT_HALF_LIFE_S,
    DEFAULT_PRIOR_WEIGHT,
    FrictionMap,
    n_cells,
)
from services.activemap.limits import SpeedLimits
from services.activemap.spat import SignalSite, SpatTable
from services.common.signal_timing import DEFAULT_FUTURE_BOUNDARIES
from services.contract import (
    FrictionProfile,
    GpsSample,
    Road,
    SignalState,
    SpatUpdate,
    SpeedLimitUpdate,
    TyreSample,
)
from services.contract.scenario import Scenario
from services.geometry import road_from_scenario

DEFAULT_SPAT_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class MapConfig:
    """Tunables of the active map (SI units)."""

    spat_timeout_s: float = DEFAULT_SPAT_TIMEOUT_S
    """A signal is stale when its newest SPaT is older than this on the site clock, s."""
    cell_m: float = DEFAULT_CELL_M
    """Length of a friction cell, m."""
    half_life_s: float = DEFAULT_HALF_LIFE_S
    """Half-life of a tyre report's weight, s."""
    prior_weight: float = DEFAULT_PRIOR_WEIGHT
    """Weight of the static friction prior, in fully confident reports."""
    future_boundaries: int = DEFAULT_FUTURE_BOUNDARIES
    """Phase ends after now listed for a signal with a plan (>= 3)."""
    max_ahead_s: float = DEFAULT_MAX_AHEAD_S
    """Largest step forward a message may make the site clock take, s."""


def cell_priors(scenario: Scenario, length_m: float, cell_m: float) -> list[float]:
    """The scenario friction at the centre of each cell of the road, in cell order."""
    n = n_cells(length_m, cell_m)
    return [scenario.mu_at(0.5 * (k * cell_m + min((k + 1) * cell_m, length_m))) for k in range(n)]


class ActiveMap:
    """Static roads, SPaT, friction and speed limits of one site."""

    def __init__(
        self, roads: list[Road], priors: dict[str, list[float]], config: MapConfig | None = None
    ) -> None:
        self.config = config or MapConfig()
        cfg = self.config
        self.clock = MessageClock(cfg.max_ahead_s)
        self.limits = SpeedLimits(roads)
        self.spat = SpatTable(
            [SignalSite(s.signal_id, r.road_id, s.s_m) for r in roads for s in r.signals],
            cfg.spat_timeout_s,
            cfg.future_boundaries,
        )
        self.friction_map = FrictionMap(
            roads,
            priors,
            cell_m=cfg.cell_m,
            half_life_s=cfg.half_life_s,
            prior_weight=cfg.prior_weight,
        )

    @classmethod
    def from_scenario(cls, scenario: Scenario, config: MapConfig | None = None) -> "ActiveMap":
        """The active map of a scenario's road, signals and friction spans."""
        cfg = config or MapConfig()
        road = road_from_scenario(scenario)
        priors = {road.road_id: cell_priors(scenario, road.length_m, cfg.cell_m)}
        return cls([road], priors, cfg)

    @property
    def now(self) -> float | None:
        """The site clock, s (None before the first message)."""
        return self.clock.now

    @property
    def road_ids(self) -> list[str]:
        """Ids of the static roads."""
        return list(self.limits.static)

    @property
    def signal_ids(self) -> list[str]:
        """Ids of the signals of the static map."""
        return list(self.spat.sites)

    def on_spat(self, update: SpatUpdate) -> None:
        """Accept a SPaT update (see `spat`); it advances the site clock, and its
        `received_at` is the site clock once it is accepted (message time, like everything)."""
        self.clock.check(update.timestamp)
        self.spat.validate(update)
        received_at = self.clock.advance(update.timestamp)
        self.spat.accept(update, received_at)

    def on_limit(self, update: SpeedLimitUpdate) -> None:
        """Accept a speed-limit update (see `limits`); it does not move the site clock."""
        self.limits.apply(update)

    def on_tyre(self, sample: TyreSample) -> tuple[str, int]:
        """Add a tyre report; return its (road id, cell). It advances the site clock."""
        self.clock.check(sample.timestamp)
        cell = self.friction_map.add(sample)
        self.clock.advance(sample.timestamp)
        return cell

    def on_gps(self, sample: GpsSample) -> None:
        """A vehicle's GPS fix only advances the site clock."""
        self.clock.check(sample.timestamp)
        self.clock.advance(sample.timestamp)

    def roads(self) -> dict[str, Road]:
        """Every road with the speed limits in force now."""
        return self.limits.roads(self.now)

    def signals(self) -> dict[str, SignalState]:
        """Every signal of the static map, now."""
        return self.spat.states(self.now)

    def friction(self, road_id: str) -> FrictionProfile:
        """The friction profile of one road, now."""
        return self.friction_map.profile(road_id, self.now)
