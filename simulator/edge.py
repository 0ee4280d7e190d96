"""The edge side of an in-process run: what the advisory service does with a vehicle's samples.

For each vehicle the edge keeps the latest CAN and tyre samples that reached it; each GPS fix
that reaches it is localized (map matching: fix -> abscissa s, paper "Localization" block, then
the advisory service's own filter `services.advisory.localization.LocalizationFilter`) and
handed with the latest CAN speed/acceleration to the driver's edge half (`Driver.advise`), whose
wall time is measured. A fix off the road gives no advice (counted). "Now" is the sample's time.

The runner talks to an edge through `VehicleEdge`: each step it hands over the messages that
reached the edge (`exchange`) and sends the advices returned down the link. `Edge` is the
in-process one; `simulator.zenoh_edge.ZenohEdge` answers the same call through the real services.
"""

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from services.advisory.localization import LocalizationFilter
from services.contract.models import CanSample, GpsSample, TyreSample
from services.geometry.matching import MapMatcher
from services.geometry.road import RoadGeometry
from simulator.drivers.base import Advice, Driver, EdgeSample

VehicleMessage = GpsSample | CanSample | TyreSample


@dataclass
class EdgeStats:
    """What the edge did for one vehicle."""

    samples: int = 0
    off_road: int = 0
    advices: int = 0
    compute_ms: list[float] = field(default_factory=list)


class VehicleEdge(Protocol):
    """The edge of one vehicle's run, as the runner uses it."""

    stats: EdgeStats

    def exchange(
        self, t_s: float, arrivals: Sequence[tuple[float, VehicleMessage]]
    ) -> list[tuple[float, Advice]]:
        """At step time `t_s`, take the (arrival time, message) pairs that reached the edge, in
        arrival order; return (time the advice left the edge, advice) pairs, in order."""
        ...

    def close(self) -> None:
        """The run is over (the vehicle left the road or the scenario ended)."""
        ...


class Edge:
    """The in-process edge for one vehicle and one driver."""

    def __init__(self, driver: Driver, geometry: RoadGeometry) -> None:
        self.driver = driver
        self.matcher = MapMatcher([geometry])
        self.can: CanSample | None = None
        self.tyre: TyreSample | None = None
        self.localization = LocalizationFilter()
        self.stats = EdgeStats()

    def receive(self, message: VehicleMessage) -> Advice | None:
        """Take one message from the vehicle; returns the advice it produced, if any."""
        if isinstance(message, CanSample):
            self.can = message
            return None
        if isinstance(message, TyreSample):
            self.tyre = message
            return None
        self.stats.samples += 1
        match = self.matcher.match(message.lat, message.lon, message.heading_deg, message.speed_mps)
        if match is None:
            self.stats.off_road += 1
            self.localization.reset()
            return None
        can = self.can
        v = can.speed_mps if can is not None else (message.speed_mps or 0.0)
        a = can.accel_mps2 if can is not None and can.accel_mps2 is not None else 0.0
        sample = EdgeSample(
            vehicle_id=message.vehicle_id,
            t_s=message.timestamp,
            s_m=self.localization.update(match.road_id, match.s_m, message.timestamp, v),
            v_mps=v,
            a_mps2=a,
            mu=self.tyre.mu if self.tyre is not None else None,
            gps=message,
        )
        t0 = time.perf_counter()
        advice = self.driver.advise(sample)
        self.stats.compute_ms.append((time.perf_counter() - t0) * 1e3)
        if advice is not None:
            self.stats.advices += 1
        return advice

    def exchange(
        self, t_s: float, arrivals: Sequence[tuple[float, VehicleMessage]]
    ) -> list[tuple[float, Advice]]:
        """Answer each arrived message in turn; an advice leaves when its sample arrived."""
        out: list[tuple[float, Advice]] = []
        for arrived_at, message in arrivals:
            advice = self.receive(message)
            if advice is not None:
                out.append((arrived_at, advice))
        return out

    def close(self) -> None:
        """Nothing to release in process."""
