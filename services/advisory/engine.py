"""One vehicle's decision at the edge: Localization -> Activation Check -> MTLA (-> NMPC) ->
`Advisory` (paper Fig. TLA_scheme). Pure: no Zenoh inside; the service feeds it samples.

Per GPS sample:
1. Localization: the fix is map-matched (`SiteMap.matcher`); off every road -> warning none,
   reason `off-road`; on a road, s is filtered with the CAN speed as odometry
   (`localization.LocalizationFilter`: odometry only when slow, never reversing).
2. The speed is the newest CAN `speed_mps` if it is at most `can_max_age_s` older than the fix,
   else the fix's own `speed_mps`, else the last known speed, else 0 (choice: the advice must
   not wait for CAN; the paper takes v from the CAN bus).
3. The MTLA decides (`advise_mtla`, with this vehicle's previous result for the activation
   latch and the hysteresis); with mode `nmpc` an `Optimizer` refines it (the NMPC, whose own
   fallback to the MTLA reference is reported in `reason`).
"Now" is the sample's timestamp throughout.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from services.advisory.corridor import Corridor
from services.advisory.localization import LocalizationFilter, LocalizationParams
from services.advisory.mtla import MtlaParams, MtlaResult, advise_mtla
from services.advisory.site_map import SiteMap
from services.contract import Advisory, CanSample, GpsSample, Reason

DEFAULT_CAN_MAX_AGE_S = 1.0
"""CAN samples older than this (relative to the fix) are not used for the speed, s."""


class Optimizer(Protocol):
    """Refines an MTLA result into an optimal profile (the NMPC); one instance per vehicle."""

    def advise(
        self, result: MtlaResult, a_mps2: float, corridor: Corridor, started: float
    ) -> Advisory:
        """The Advisory for `result`, optimised from the current acceleration `a_mps2` (m/s^2);
        `started` is the `time.perf_counter()` at which the decision began (for compute_ms)."""
        ...

    def forget(self) -> None:
        """Drop what is kept between decisions (the warm start)."""
        ...


@dataclass(frozen=True)
class EngineConfig:
    """How decisions are made for every vehicle of a service."""

    mode: str = "mtla"
    params: MtlaParams = field(default_factory=MtlaParams)
    localization: LocalizationParams = field(default_factory=LocalizationParams)
    can_max_age_s: float = DEFAULT_CAN_MAX_AGE_S


class VehicleAdvisor:
    """The decision state of one vehicle: last CAN, previous MTLA result, optimizer."""

    def __init__(
        self,
        vehicle_id: str,
        config: EngineConfig,
        optimizer: Optimizer | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.config = config
        self.optimizer = optimizer
        self._clock = clock
        self.can: CanSample | None = None
        self.previous: MtlaResult | None = None
        self.previous_road: str | None = None
        self.last_speed_mps: float | None = None
        self.localization = LocalizationFilter(config.localization)

    def on_can(self, sample: CanSample) -> None:
        """Keep the newest CAN sample."""
        if self.can is None or sample.timestamp >= self.can.timestamp:
            self.can = sample

    def speed_and_accel(self, gps: GpsSample) -> tuple[float, float]:
        """Speed (m/s) and acceleration (m/s^2) at the fix (see the module docstring)."""
        can = self.can
        if can is not None and abs(gps.timestamp - can.timestamp) <= self.config.can_max_age_s:
            return can.speed_mps, can.accel_mps2 or 0.0
        if gps.speed_mps is not None:
            return gps.speed_mps, 0.0
        return (self.last_speed_mps or 0.0), 0.0

    def decide(self, site: SiteMap, gps: GpsSample) -> Advisory:
        """The advisory answering `gps` (one per GPS sample)."""
        start = self._clock()
        mode = self.config.mode
        v, a = self.speed_and_accel(gps)
        self.last_speed_mps = v
        match = site.matcher().match(gps.lat, gps.lon, gps.heading_deg, v)
        corridor = site.corridor(match.road_id, gps.timestamp) if match is not None else None
        if match is None or corridor is None:
            self.previous = None
            self.localization.reset()
            return Advisory(
                vehicle_id=self.vehicle_id,
                timestamp=gps.timestamp,
                sample_timestamp=gps.timestamp,
                warning="none",
                reason=Reason.OFF_ROAD.value,
                mode="nmpc" if mode == "nmpc" else "mtla",
                compute_ms=(self._clock() - start) * 1e3,
            )
        if match.road_id != self.previous_road:
            self.previous = None
            self.previous_road = match.road_id
            if self.optimizer is not None:
                self.optimizer.forget()
        s_m = self.localization.update(match.road_id, match.s_m, gps.timestamp, v)
        result = advise_mtla(corridor, s_m, v, gps.timestamp, self.config.params, self.previous)
        self.previous = result
        if self.optimizer is not None:
            return self.optimizer.advise(result, a, corridor, start)
        return result.to_advisory(
            self.vehicle_id,
            gps.timestamp,
            (self._clock() - start) * 1e3,
            mode="mtla",
            road_id=match.road_id,
        )
