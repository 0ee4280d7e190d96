"""Helpers of the advisory service tests: the client session (vehicles and, when asked, the
map), a running advisory service, and GPS fixes on the paper road."""

import queue
import time
from dataclasses import dataclass, field

import zenoh

from services.advisory.service import AdvisoryService
from services.common.runner import BackgroundService
from services.common.signal_timing import signal_state_from_plan
from services.common.zenoh_io import declare_replier, encoded, put_model
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import (
    Advisory,
    CanSample,
    GpsSample,
    Road,
    ServiceStats,
    SignalState,
    decode,
    keys,
)
from services.contract.models import Contract
from services.contract.scenario import Scenario
from services.geometry import RoadGeometry, road_from_scenario
from tests.support.waiting import wait_matching

SITE = "demo"
TIMEOUT_S = 5.0
T0 = 1_050.0
"""Site time the tests start at, s: a cycle start of every plan of the paper road."""


def session_config(*, listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    """A session on loopback, multicast off, no scouting delay: the router the test's own
    session is (`listen`: it links every service, as `zenohd` would), or a peer connecting to
    it (a peer does not route between two other peers)."""
    settings = ZenohSettings(
        listen=[listen] if listen else [],
        connect=[connect] if connect else [],
        mode="router" if listen else "peer",
    )
    conf = build_config(settings)
    conf.insert_json5("scouting/delay", "0")  # do not wait 0.5 s for peers to scout
    return conf


@dataclass
class PaperRoad:
    """The paper road as the active map states it, and fixes on it."""

    scenario: Scenario
    road: Road = field(init=False)
    geometry: RoadGeometry = field(init=False)

    def __post_init__(self) -> None:
        self.road = road_from_scenario(self.scenario)
        self.geometry = RoadGeometry.from_road(self.road)

    def signals(self, t_s: float) -> list[SignalState]:
        return [
            signal_state_from_plan(s.id, self.road.road_id, s.s_m, s.plan(), t_s)
            for s in self.scenario.signals
        ]

    def fix(
        self, vehicle: str, s_m: float, t_s: float, speed_mps: float | None = 11.0
    ) -> GpsSample:
        lat, lon, heading = self.geometry.position_at(s_m)
        return GpsSample(
            vehicle_id=vehicle,
            timestamp=t_s,
            lat=lat,
            lon=lon,
            heading_deg=heading,
            speed_mps=speed_mps,
        )


@dataclass
class Client:
    """The test's session: vehicles publish through it, advisories are collected from it, and
    it can act as the active map (`serve_map`)."""

    session: zenoh.Session
    endpoint: str
    advisories: "queue.Queue[Advisory]" = field(default_factory=queue.Queue)
    _map: dict[str, Contract] = field(default_factory=dict)
    _held: list[object] = field(default_factory=list)

    def put(self, key: str, message: Contract) -> None:
        put_model(self.session, key, message)

    def gps(self, fix: GpsSample, vehicle: str | None = None) -> None:
        self.put(keys.VEHICLE_GPS.key(site=SITE, vehicle=vehicle or fix.vehicle_id), fix)

    def can(self, sample: CanSample) -> None:
        self.put(keys.VEHICLE_CAN.key(site=SITE, vehicle=sample.vehicle_id), sample)

    def serve_map(self, road: Road, signals: list[SignalState]) -> None:
        """Answer gets on the map like the active map does (the messages given)."""
        self.update_map(road, *signals, publish=False)
        self._held.append(
            declare_replier(
                self.session,
                keys.map_all(SITE),
                lambda: [encoded(k, m) for k, m in list(self._map.items())],
            )
        )

    @property
    def serves_map(self) -> bool:
        """Whether this client answers gets on the map (`serve_map`)."""
        return bool(self._held)

    def update_map(self, *messages: Road | SignalState, publish: bool = True) -> None:
        for m in messages:
            if isinstance(m, Road):
                key = keys.MAP_ROAD.key(site=SITE, road=m.road_id)
            else:
                key = keys.MAP_SIGNAL.key(site=SITE, signal=m.signal_id)
            self._map[key] = m
            if publish:
                self.put(key, m)

    def next_advisory(self, vehicle: str | None = None, timeout_s: float = TIMEOUT_S) -> Advisory:
        """The next advisory (for `vehicle`, skipping others' when given)."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no advisory for {vehicle or 'any vehicle'}")
            try:
                advisory = self.advisories.get(timeout=left)
            except queue.Empty:
                continue
            if vehicle is None or advisory.vehicle_id == vehicle:
                return advisory

    def collect(self, quiet_s: float = 0.3) -> list[Advisory]:
        """Every advisory received until none has come for `quiet_s`."""
        out: list[Advisory] = []
        while True:
            try:
                out.append(self.advisories.get(timeout=quiet_s))
            except queue.Empty:
                return out

    def stats(self, instance: str) -> ServiceStats:
        key = keys.STATS.key(site=SITE, service="advisory", instance=instance)
        for reply in self.session.get(key, timeout=TIMEOUT_S):
            assert reply.ok is not None
            return decode(ServiceStats, reply.ok.payload.to_bytes(), str(reply.ok.encoding))
        raise AssertionError(f"no stats on {key}")

    def alive(self, service: str, instance: str) -> bool:
        key = keys.ALIVE_SERVICE.key(site=SITE, service=service, instance=instance)
        return any(r.ok is not None for r in self.session.liveliness().get(key, timeout=1.0))

    def wait_matching(self, key: str) -> None:
        wait_matching(self.session, key, TIMEOUT_S)


@dataclass
class RunningAdvisory:
    service: AdvisoryService
    runner: BackgroundService
    session: zenoh.Session

    def stop(self) -> None:
        try:
            self.runner.stop()
        finally:
            self.session.close()


def advisory_of(sample: zenoh.Sample) -> Advisory:
    return decode(Advisory, sample.payload.to_bytes(), str(sample.encoding))
