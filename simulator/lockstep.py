"""A scenario in lock-step through the real services (`tla scenario run FILE --via-zenoh`).

The same runner as in process (`simulator.runner.run_scenario`): the same vehicles, sensors,
link (latency and loss in simulated time), drivers' vehicle halves and outputs; only the edge
differs. An advised driver's edge is a `simulator.zenoh_edge.ZenohEdge`: its advice comes from
the advisory service, which computes it from the active map's signal data, itself fed by the
SPaT the simulator publishes. The baseline driver takes no advice and runs in process.

Services:
- embedded (no `connect` settings): one Zenoh peer in this process listening on a free
  loopback port (`tcp/127.0.0.1:<port>`, logged, so outside tools can watch), with an active
  map of the scenario's road (in-memory database) and an advisory service on it, both as
  `BackgroundService`s. Each advised driver gets fresh services in its own mode (`mtla`,
  `nmpc`), so every driver starts on a fresh site clock;
- connected: running services (`tla activemap --map FILE`, `tla advisory --mode M`) reached
  through the settings given; both must be alive on the site, the advisory's mode is `mode`
  (default mtla) and only that advised driver can run.

Time: vehicle runs go one after the other, each published at `epoch + t` (`simulator.spat_feed`):
0 for the first run on fresh services, else the first multiple of the signals' common cycle
(or, without one, the time itself) at which the run's first message is `EPOCH_GAP_S` after
the latest time the site has seen (the newest `SignalState` of a connected active map, the
previous run's messages). The site clock thus only moves forward, as the active map requires.
"""

import json
import logging
import socket
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from services.activemap.core import ActiveMap, MapConfig
from services.activemap.service import ActiveMapService
from services.activemap.store import MEMORY, MapStore
from services.advisory.engine import EngineConfig
from services.advisory.service import AdvisoryService
from services.common.counters import Counters
from services.common.runner import BackgroundService
from services.common.zenoh_io import declare_alive
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import decode, keys
from services.contract.models import SignalState
from services.contract.scenario import Scenario, VehicleSpec
from services.geometry.road import RoadGeometry
from simulator.drivers import Driver, make_driver
from simulator.remote_driver import ADVISED, RemoteDriver
from simulator.report import write_outputs
from simulator.runner import RunConfig, ScenarioRun, run_scenario
from simulator.signals import controllers_from_scenario
from simulator.spat_feed import SpatFeed, common_cycle_s, epoch_after
from simulator.zenoh_edge import (
    DEFAULT_DEADLINE_S,
    SERVICE,
    LockstepBus,
    LockstepError,
    ZenohEdge,
    ZenohEdgeStats,
)

EPOCH_GAP_S = 1.0
"""A run's first message comes at least this long after the site's latest time, s."""
READY_TIMEOUT_S = 10.0
"""How long to wait for services to be ready (embedded) or alive (connected), s."""
INSTANCE = "lockstep"

log = logging.getLogger("tla.simulator")


@dataclass(frozen=True)
class ZenohRunOptions:
    """Where a lock-step run finds its services (see the module docstring)."""

    site: str = keys.DEFAULT_SITE
    mode: str | None = None
    """Mode of the connected advisory (default mtla); embedded: None = each driver's own."""
    connect: ZenohSettings | None = None
    """Settings of a session reaching running services; None: embedded services."""
    listen: tuple[str, ...] = ()
    """Endpoints the embedded peer listens on (default: a free loopback port)."""
    deadline_s: float = DEFAULT_DEADLINE_S
    ready_timeout_s: float = READY_TIMEOUT_S
    """How long to wait for connected services to be alive, s."""


@dataclass
class ZenohRun:
    """A lock-step run: the scenario run and what went through Zenoh per advised driver."""

    result: ScenarioRun
    stats: dict[str, list[ZenohEdgeStats]]
    epochs: dict[str, list[float]]
    services: str
    """`embedded (<endpoint>)` or `connected`"""
    options: ZenohRunOptions = field(default_factory=ZenohRunOptions)


def free_loopback_endpoint() -> str:
    """`tcp/127.0.0.1:<port>` with a port free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """A Zenoh session that does not wait for scouting (its peers are given)."""
    conf = build_config(settings)
    conf.insert_json5("scouting/delay", "0")
    return zenoh.open(conf)


class EmbeddedServices:
    """The active map and an advisory service on one session, restartable in another mode."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, site: str) -> None:
        self.session = session
        self.scenario = scenario
        self.site = site
        self.mode: str | None = None
        self._running: list[BackgroundService] = []

    def start(self, mode: str) -> None:
        """(Re)start both services, the advisory in `mode`; returns once they serve."""
        self.stop()
        store = MapStore(MEMORY)
        amap = ActiveMapService(
            self.session,
            ActiveMap.from_scenario(self.scenario, MapConfig()),
            store,
            site=self.site,
            instance=INSTANCE,
        )
        self._running.append(BackgroundService(amap.run, "activemap").start())
        if not amap.ready.wait(READY_TIMEOUT_S):
            raise LockstepError("the embedded active map did not start")
        advisory = AdvisoryService(
            self.session, site=self.site, instance=INSTANCE, config=EngineConfig(mode=mode)
        )
        self._running.append(BackgroundService(advisory.run, "advisory").start())
        if not advisory.ready.wait(READY_TIMEOUT_S) or not advisory.site_map.ready:
            raise LockstepError("the embedded advisory service did not start with the map")
        self.mode = mode

    def stop(self) -> None:
        """Stop the services (advisory first)."""
        while self._running:
            self._running.pop().stop()
        self.mode = None


def _alive_services(session: zenoh.Session, site: str) -> set[str]:
    found: set[str] = set()
    for reply in session.liveliness().get(keys.ALIVE_SERVICE.wildcard(site=site), timeout=1.0):
        if reply.ok is not None:
            key = str(reply.ok.key_expr)
            if keys.ALIVE_SERVICE.matches(key) and not keys.ALIVE_VEHICLE.matches(key):
                found.add(keys.ALIVE_SERVICE.parse(key)["service"])
    return found


def check_connected(
    session: zenoh.Session, scenario: Scenario, site: str, timeout_s: float = READY_TIMEOUT_S
) -> float | None:
    """Wait until an active map and an advisory are alive on `site` and the map has the
    scenario's road; return the newest signal time the map holds (None if none), s."""
    deadline = time.monotonic() + timeout_s
    alive: set[str] = set()
    while not {"activemap", "advisory"} <= alive:
        alive = _alive_services(session, site)
        if time.monotonic() > deadline:
            missing = {"activemap", "advisory"} - alive
            raise LockstepError(
                f"no {' and no '.join(sorted(missing))} alive on site {site!r} "
                f"(liveliness {keys.alive_all(site)}) within {timeout_s:g} s"
            )
        time.sleep(0.05)
    road_key = keys.MAP_ROAD.key(site=site, road=scenario.road.id)
    if not any(r.ok is not None for r in session.get(road_key, timeout=2.0)):
        raise LockstepError(f"the active map of site {site!r} has no road {scenario.road.id!r}")
    newest: float | None = None
    for reply in session.get(keys.MAP_SIGNAL.wildcard(site=site), timeout=2.0):
        if reply.ok is None:
            continue
        state = decode(SignalState, reply.ok.payload.to_bytes(), str(reply.ok.encoding))
        for t in (state.timestamp, state.received_at):
            if t is not None and (newest is None or t > newest):
                newest = t
    return newest


def advised_via_zenoh(drivers: Sequence[str], mode: str | None) -> list[str]:
    """The drivers whose advice goes through Zenoh; ValueError for an advised driver that the
    fixed `mode` cannot serve."""
    advised = [d for d in drivers if d in ADVISED]
    if mode is not None:
        other = [d for d in advised if d != mode]
        if other:
            raise ValueError(
                f"driver {', '.join(other)} needs an advisory in mode {other[0]}; "
                f"the advisory runs in mode {mode}"
            )
    return advised


def epoch_for(high_water: float | None, vehicle: VehicleSpec, cycle_s: float | None) -> float:
    """The epoch of a vehicle's run on a site whose latest time is `high_water` (module doc)."""
    if high_water is None:
        return 0.0
    return max(0.0, epoch_after(high_water + EPOCH_GAP_S - vehicle.start_time_s, cycle_s))


@contextmanager
def _session_and_services(
    scenario: Scenario, options: ZenohRunOptions
) -> Iterator[tuple[zenoh.Session, EmbeddedServices | None, str, float | None]]:
    if options.connect is not None:
        session = open_session(options.connect)
        try:
            newest = check_connected(session, scenario, options.site, options.ready_timeout_s)
            yield session, None, "connected", newest
        finally:
            session.close()  # type: ignore[no-untyped-call]
        return
    endpoints = list(options.listen) or [free_loopback_endpoint()]
    session = open_session(ZenohSettings(listen=endpoints))
    services = EmbeddedServices(session, scenario, options.site)
    where = ", ".join(endpoints)
    log.info("lock-step: embedded Zenoh peer listening on %s, site %s", where, options.site)
    try:
        yield session, services, f"embedded ({where})", None
    finally:
        try:
            services.stop()
        finally:
            session.close()  # type: ignore[no-untyped-call]


def run_via_zenoh(
    scenario: Scenario,
    drivers: Sequence[str],
    config: RunConfig | None = None,
    options: ZenohRunOptions | None = None,
) -> ZenohRun:
    """Run `scenario` with `drivers`, the advised ones through the services (module doc).

    Raises ValueError for a driver the advisory's fixed mode cannot serve, `LockstepError`
    when the services are missing or do not answer.
    """
    config = config or RunConfig()
    options = options or ZenohRunOptions()
    remote = advised_via_zenoh(drivers, options.mode)
    cycle = common_cycle_s(s.cycle_s for s in scenario.signals)
    latency = scenario.network.latency_ms / 1e3
    stats: dict[str, list[ZenohEdgeStats]] = {d: [] for d in remote}
    epochs: dict[str, list[float]] = {d: [] for d in remote}
    edges: list[ZenohEdge] = []
    with _session_and_services(scenario, options) as (session, services, where, newest):
        counters = Counters(SERVICE, INSTANCE)
        bus = LockstepBus(session, options.site, counters)
        bus.high_water = newest
        alive = declare_alive(session, options.site, SERVICE, INSTANCE)

        def make_edge(driver: Driver, vehicle: VehicleSpec, geometry: RoadGeometry) -> ZenohEdge:
            mode = driver.name
            if services is not None and services.mode != mode:
                services.start(mode)
                bus.reset()
            epoch = epoch_for(bus.high_water, vehicle, cycle)
            feed = SpatFeed(
                controllers_from_scenario(scenario, config.spat_refresh_s),
                config.spat_refresh_s,
                epoch,
            )
            edge = ZenohEdge(
                bus,
                vehicle.id,
                feed,
                start_s=vehicle.start_time_s,
                latency_s=latency,
                mode=options.mode or mode,
                deadline_s=options.deadline_s,
            )
            edges.append(edge)
            stats[mode].append(edge.zenoh)
            epochs[mode].append(epoch)
            return edge

        def make(name: str) -> Driver:
            return RemoteDriver(name) if name in remote else make_driver(name)

        try:
            result = run_scenario(
                scenario, drivers, config, edge_factory=make_edge, driver_factory=make
            )
        finally:
            for edge in edges:
                edge.close()
            alive.undeclare()  # type: ignore[no-untyped-call]
            bus.close()
    return ZenohRun(result, stats, epochs, where, options)


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p99": None, "max": None}
    arr = np.asarray(values, dtype=float)
    return {
        "p50": float(np.percentile(arr, 50)),
        "p99": float(np.percentile(arr, 99)),
        "max": float(arr.max()),
    }


def zenoh_summary(run: ZenohRun) -> dict[str, dict[str, Any]]:
    """Per driver: `via_zenoh`, and for the advised ones what went through Zenoh."""
    out: dict[str, dict[str, Any]] = {}
    for name in run.result.runs:
        per = run.stats.get(name)
        if per is None:
            out[name] = {"via_zenoh": False}
            continue
        steps = sum(z.steps for z in per)
        wall = sum(z.wall_s for z in per)
        out[name] = {
            "via_zenoh": True,
            "zenoh": {
                "services": run.services,
                "site": run.options.site,
                "advisory_mode": run.options.mode or name,
                "deadline_s": run.options.deadline_s,
                "epochs_s": run.epochs[name],
                "fixes": sum(z.fixes for z in per),
                "advisories": sum(z.advisories for z in per),
                "misses": sum(z.misses for z in per),
                "late": sum(z.late for z in per),
                "no_advice": sum(z.no_advice for z in per),
                "wrong_mode": sum(z.wrong_mode for z in per),
                "spat_updates": sum(z.spat_updates for z in per),
                "spat_unanswered": sum(z.spat_unanswered for z in per),
                "steps": steps,
                "wall_s": wall,
                "steps_per_s": steps / wall if wall > 0 else None,
                "round_trip_ms": _percentiles([x for z in per for x in z.round_trip_ms]),
            },
        }
    return out


def write_zenoh_outputs(run: ZenohRun, out_dir: Path) -> list[Path]:
    """The in-process outputs (`simulator.report.write_outputs`), with `zenoh_summary` merged
    into each driver's object of summary.json."""
    written = write_outputs(run.result, out_dir)
    path = out_dir / "summary.json"
    summary = json.loads(path.read_text(encoding="utf-8"))
    for name, extra in zenoh_summary(run).items():
        summary[name].update(extra)
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return written


__all__ = [
    "EmbeddedServices",
    "LockstepError",
    "ZenohRun",
    "ZenohRunOptions",
    "run_via_zenoh",
    "write_zenoh_outputs",
    "zenoh_summary",
]
