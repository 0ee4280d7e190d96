"""`tla simulate`: a scenario in (scaled) real time on Zenoh, as its controllers and vehicles
would publish it.

Every control step `dt_s` of simulated time (`dt_s / speed` of wall time), in this order:
1. the signal controllers publish their SPaT on `tla/{site}/ingest/spat/{signal}`
   (`simulator.spat_feed.SpatFeed`: the first time, on every phase change, every `refresh_s`);
2. vehicles whose start time has come enter the road (liveliness token
   `tla/{site}/alive/vehicle/{id}` declared); every vehicle on the road samples its sensors
   (`simulator.sensors`, GPS/CAN/tyre at their rates) and sends the samples up its link
   (the scenario's latency and loss, in simulated time);
3. the advisories received since the last step on `tla/{site}/vehicle/{id}/advisory` (matched
   to the fixes sent, by `sample_timestamp`) go down the link; the driver acts on the newest
   delivered one (`simulator.remote_driver`), the vehicle model advances one step, and a vehicle
   reaching the road end leaves (its token goes);
4. the samples the uplink delivers are published on `tla/{site}/vehicle/{id}/gps|can|tyre`
   when they arrive (after the SPaT of their step), `latency` after they were taken.

Time: every timestamp is simulated time, `epoch + t` with t the scenario time; the first epoch
is 0, or, when the site already has signal data (a running active map), the first multiple of
the signals' common cycle after it, so that its "older than current" and staleness checks
keep working. `--loop`: a loop ends after the scenario's duration or when every vehicle has
left the road; the clock keeps running, the lights keep publishing, and the next loop starts
at the next multiple of the common cycle (`simulator.spat_feed.epoch_after`), where the lights
are where they were at t = 0 — so the published plans stay the same. Without a common cycle
(below 240 s) the next loop starts at once and the plans are published shifted by the epoch.
Vehicles enter at the first step at or after their start time.

Pacing: wall time follows simulated time at `speed`; when the simulator falls more than
`MAX_LAG_S` of wall time behind, it stops trying to catch up (the backlog is dropped, counted as
`lag_resets`, logged) rather than running faster than asked.

Liveliness `tla/{site}/alive/simulator/{instance}`; counters (published samples, advisories
accepted and rejected) on `tla/{site}/stats/simulator/{instance}`.
"""

import asyncio
import contextlib
import logging
import math
import threading
import time
import zlib
from dataclasses import dataclass, field

import numpy as np
import zenoh

from services.common.counters import Counters
from services.common.rejects import MessageError
from services.common.runner import BackgroundService
from services.common.zenoh_io import (
    Declared,
    declare_alive,
    declare_stats_queryable,
    decode_sample,
    put_model,
)
from services.contract import decode, keys
from services.contract.models import (
    Advisory,
    CanSample,
    GpsSample,
    Road,
    SignalState,
    SpatUpdate,
    TyreSample,
)
from services.contract.scenario import Scenario, VehicleSpec
from services.geometry.road import RoadGeometry, road_from_scenario
from simulator.drivers import Advice, Driver, DriverContext, Observation, make_driver
from simulator.edge import VehicleMessage
from simulator.energy import EnergyModel
from simulator.friction import FrictionMap
from simulator.link import Link
from simulator.remote_driver import ADVISED, RemoteDriver, advice_from_advisory
from simulator.sensors import SensorConfig, Sensors
from simulator.signals import controllers_from_scenario
from simulator.spat_feed import SpatFeed, common_cycle_s, epoch_after
from simulator.vehicle import Longitudinal, VehicleState

SERVICE = "simulator"
MAX_LAG_S = 1.0
"""Wall time behind schedule after which the simulator stops catching up, s."""
SITE_GAP_S = 1.0
"""The first epoch on a site with signal data starts at least this long after it, s."""
SHORT_SLEEP_S = 0.2
"""Shorter waits are plain sleeps (a wait on the stop event costs a task), wall s."""
FIX_MEMORY_S = 10.0
"""Fixes older than this (simulated s) no longer wait for their advisory."""

log = logging.getLogger("tla.simulator")

_PATTERNS = {
    CanSample: keys.VEHICLE_CAN,
    GpsSample: keys.VEHICLE_GPS,
    TyreSample: keys.VEHICLE_TYRE,
}


@dataclass(frozen=True)
class LiveConfig:
    """How `tla simulate` runs (simulated seconds unless stated)."""

    site: str = keys.DEFAULT_SITE
    driver: str = "mtla"
    speed: float = 1.0
    """simulated seconds per wall second"""
    loop: bool = False
    dt_s: float = 0.1
    seed: int = 0
    sensors: SensorConfig = field(default_factory=SensorConfig)
    spat_refresh_s: float = 1.0
    instance: str = "sim"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"speed must be > 0, got {self.speed}")
        if not (math.isfinite(self.dt_s) and 0.0 < self.dt_s <= 1.0):
            raise ValueError(f"dt_s must be in (0, 1] s, got {self.dt_s}")
        if self.driver not in ("baseline", *ADVISED):
            raise ValueError(f"unknown driver {self.driver!r} (baseline, mtla, nmpc)")


@dataclass(frozen=True)
class Trip:
    """One vehicle's time on the road in one loop (published times, s)."""

    vehicle_id: str
    loop: int
    entered_s: float
    left_s: float
    reached_end: bool


@dataclass
class LiveStats:
    """What a simulation did so far."""

    loops: int = 0
    steps: int = 0
    published: dict[str, int] = field(default_factory=dict)
    advisories: int = 0
    advisories_used: int = 0
    lag_resets: int = 0
    t_s: float = 0.0
    """current simulated (published) time, s"""
    trips: list[Trip] = field(default_factory=list)


class LiveVehicle:
    """One vehicle on the road in real time: sensors, links, driver and model."""

    def __init__(
        self,
        scenario: Scenario,
        spec: VehicleSpec,
        *,
        driver: Driver,
        config: LiveConfig,
        road: Road,
        geometry: RoadGeometry,
        t_s: float,
        loop: int,
    ) -> None:
        self.id = spec.id
        self.length_m = road.length_m
        seq = np.random.SeedSequence([config.seed, zlib.crc32(spec.id.encode()), loop])
        rng_sensors, rng_up, rng_down, rng_driver = (np.random.default_rng(s) for s in seq.spawn(4))
        model = scenario.vehicle_model
        self.fmap = FrictionMap(scenario)
        self.dyn = Longitudinal(model)
        energy = EnergyModel(model)
        self.driver = driver
        driver.reset(
            DriverContext(
                scenario=scenario,
                vehicle=spec,
                model=model,
                road=road,
                signals=controllers_from_scenario(scenario, config.spat_refresh_s),
                friction=self.fmap,
                friction_profile=self.fmap.to_profile(),
                dt_s=config.dt_s,
                rng=rng_driver,
            )
        )
        self.sensors = Sensors(
            config.sensors, spec.id, geometry=geometry, energy=energy, dt_s=config.dt_s,
            rng=rng_sensors,
        )  # fmt: skip
        latency = scenario.network.latency_ms / 1e3
        self.uplink: Link[VehicleMessage] = Link(latency, scenario.network.loss, rng_up)
        self.downlink: Link[Advice] = Link(latency, scenario.network.loss, rng_down)
        self.dt = config.dt_s
        self.state = VehicleState(t_s, spec.start_s_m, spec.v0_kmh / 3.6)
        self.k = 0
        self.a_prev = 0.0
        self.force_prev = 0.0
        self.advice: Advice | None = None
        self.fixes: dict[float, float] = {}
        """published stamp -> scenario time of the fixes still waiting for their advisory"""
        self.finished = False
        self.entered_s = t_s
        self.loop = loop

    def sense(self) -> None:
        """Sample the sensors at the current state and send the samples up the link."""
        st = self.state
        batch = self.sensors.sample(
            self.k,
            st.t_s,
            s_m=st.s_m,
            v_mps=st.v_mps,
            a_mps2=self.a_prev,
            force_n=self.force_prev,
            mu=self.fmap.mu_at(st.s_m),
        )
        for msg in (batch.can, batch.tyre, batch.gps):
            if msg is not None:
                self.uplink.send(st.t_s, msg)

    def act(self) -> None:
        """Take the advice delivered, command, and advance one step."""
        st = self.state
        for _, adv in self.downlink.receive(st.t_s):
            if self.advice is None or adv.sample_t_s >= self.advice.sample_t_s:
                self.advice = adv
        mu = self.fmap.mu_at(st.s_m)
        cmd = self.driver.command(
            Observation(st.t_s, st.s_m, st.v_mps, self.a_prev, mu, self.advice)
        )
        res = self.dyn.step(st, cmd.accel_mps2, self.dt, mu)
        self.a_prev, self.force_prev = res.a_mps2, res.force_n
        self.k += 1
        self.state = VehicleState(st.t_s + self.dt, res.state.s_m, res.state.v_mps)
        if self.state.s_m >= self.length_m:
            self.finished = True

    def forget_old_fixes(self, t_s: float) -> None:
        """Stop waiting for the advisories of fixes taken before `t_s - FIX_MEMORY_S`."""
        old = [k for k, t in self.fixes.items() if t < t_s - FIX_MEMORY_S]
        for k in old:
            del self.fixes[k]


@dataclass
class _Running:
    """What the loop of one `Simulation.run` carries along."""

    feed: SpatFeed
    clock: "_PaceClock"
    stop: asyncio.Event


class _PaceClock:
    """Simulated time <-> wall time at `speed`."""

    def __init__(self, t_s: float, speed: float) -> None:
        self.speed = speed
        self.reset(t_s)

    def reset(self, t_s: float) -> None:
        self.t0 = t_s
        self.w0 = time.monotonic()

    def wall_of(self, t_s: float) -> float:
        return self.w0 + (t_s - self.t0) / self.speed

    def now(self) -> float:
        return self.t0 + (time.monotonic() - self.w0) * self.speed


def site_newest_time(session: zenoh.Session, site: str, timeout_s: float = 1.0) -> float | None:
    """The newest time in the signal states a running active map holds (None: none), s."""
    newest: float | None = None
    for reply in session.get(keys.MAP_SIGNAL.wildcard(site=site), timeout=timeout_s):
        if reply.ok is None:
            continue
        try:
            state = decode(SignalState, reply.ok.payload.to_bytes(), str(reply.ok.encoding))
        except ValueError:
            continue
        for t in (state.timestamp, state.received_at):
            if t is not None and (newest is None or t > newest):
                newest = t
    return newest


class Simulation:
    """A scenario published in real time on one site (see the module docstring)."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, config: LiveConfig) -> None:
        self.session = session
        self.scenario = scenario
        self.config = config
        self.road = road_from_scenario(scenario)
        self.geometry = RoadGeometry.from_road(self.road)
        self.cycle_s = common_cycle_s(s.cycle_s for s in scenario.signals)
        self.latency_s = scenario.network.latency_ms / 1e3
        self.counters = Counters(SERVICE, config.instance)
        self.stats = LiveStats()
        self.ready = threading.Event()
        """Set once the simulator publishes (its subscriber and token declared)."""
        self._declared = Declared()
        self._lock = threading.Lock()
        self._inbox: list[tuple[float, Advisory]] = []
        self._vehicles: dict[str, LiveVehicle] = {}
        self._tokens: dict[str, zenoh.LivelinessToken] = {}
        self._keys: dict[tuple[str, type], str] = {}
        self._epoch = 0.0

    # -- Zenoh side ----------------------------------------------------------------------

    def _on_advisory(self, sample: zenoh.Sample) -> None:
        try:
            advisory = decode_sample(sample, keys.VEHICLE_ADVISORY, Advisory)
        except MessageError as exc:
            self.counters.reject(keys.VEHICLE_ADVISORY.name, exc.reason, str(exc))
            return
        with self._lock:
            if advisory.vehicle_id in self._vehicles:
                self._inbox.append((time.monotonic(), advisory))

    def _put(self, message: SpatUpdate | VehicleMessage) -> None:
        if isinstance(message, SpatUpdate):
            pattern = keys.SPAT_INGEST
            key = pattern.key(site=self.config.site, signal=message.signal_id)
        else:
            pattern = _PATTERNS[type(message)]
            key = self._keys.get((message.vehicle_id, type(message)), "")
            if not key:
                key = pattern.key(site=self.config.site, vehicle=message.vehicle_id)
                self._keys[(message.vehicle_id, type(message))] = key
        put_model(self.session, key, message)
        self.counters.accept(pattern.name)
        self.stats.published[pattern.name] = self.stats.published.get(pattern.name, 0) + 1

    def _publish_arrivals(self, vehicle: LiveVehicle, t_s: float) -> None:
        epoch = self._epoch
        for _, msg in vehicle.uplink.receive(t_s):
            out = (
                msg if epoch == 0.0 else msg.model_copy(update={"timestamp": msg.timestamp + epoch})
            )
            if isinstance(msg, GpsSample):
                vehicle.fixes[out.timestamp] = msg.timestamp
            self._put(out)

    def _enter(self, spec: VehicleSpec, t_s: float, loop: int) -> None:
        name = self.config.driver
        driver = RemoteDriver(name) if name in ADVISED else make_driver(name)
        vehicle = LiveVehicle(
            self.scenario,
            spec,
            driver=driver,
            config=self.config,
            road=self.road,
            geometry=self.geometry,
            t_s=t_s,
            loop=loop,
        )
        key = keys.ALIVE_VEHICLE.key(site=self.config.site, vehicle=spec.id)
        with self._lock:
            self._vehicles[spec.id] = vehicle
        self._tokens[spec.id] = self.session.liveliness().declare_token(key)
        log.info("vehicle %s entered the road at t = %.1f s", spec.id, t_s + self._epoch)

    def _leave(self, vehicle_id: str, why: str) -> None:
        with self._lock:
            vehicle = self._vehicles.pop(vehicle_id, None)
        token = self._tokens.pop(vehicle_id, None)
        if token is not None:
            token.undeclare()  # type: ignore[no-untyped-call]
        t = self._epoch + vehicle.state.t_s if vehicle is not None else self.stats.t_s
        if vehicle is not None:
            trip = Trip(
                vehicle_id, vehicle.loop, self._epoch + vehicle.entered_s, t, vehicle.finished
            )
            self.stats.trips.append(trip)
        log.info("vehicle %s left the road at t = %.1f s (%s)", vehicle_id, t, why)

    def _deliver_advisories(self, clock: _PaceClock, t_s: float) -> None:
        with self._lock:
            inbox, self._inbox = self._inbox, []
            vehicles = dict(self._vehicles)
        for wall, advisory in inbox:
            self.stats.advisories += 1
            self.counters.accept(keys.VEHICLE_ADVISORY.name)
            vehicle = vehicles.get(advisory.vehicle_id)
            sample_t = vehicle.fixes.pop(advisory.sample_timestamp, None) if vehicle else None
            if vehicle is None or sample_t is None:
                continue  # a fix this loop did not send, or one given up on
            advice = advice_from_advisory(advisory, sample_t)
            if advice is None:
                continue
            received = clock.t0 + (wall - clock.w0) * clock.speed - self._epoch
            vehicle.downlink.send(min(received, t_s), advice)
            self.stats.advisories_used += 1

    # -- the loop ------------------------------------------------------------------------

    async def _sleep_until(self, running: _Running, t_s: float) -> None:
        clock, stop = running.clock, running.stop
        delay = clock.wall_of(t_s) - time.monotonic()
        if delay < -MAX_LAG_S:
            self.stats.lag_resets += 1
            log.warning("simulator %.1f s behind real time: dropping the backlog", -delay)
            clock.reset(t_s)
            delay = 0.0
        if delay > SHORT_SLEEP_S:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), delay)
        else:
            await asyncio.sleep(max(delay, 0.0))  # cheaper; `stop` is seen right after

    def _first_epoch(self) -> float:
        newest = site_newest_time(self.session, self.config.site)
        if newest is None:
            return 0.0
        return max(0.0, epoch_after(newest + SITE_GAP_S, self.cycle_s))

    async def run(self, stop: asyncio.Event) -> None:
        """Publish the scenario until it ends (or, with `loop`, until `stop` is set)."""
        cfg = self.config
        site = cfg.site
        self._declared.add(
            self.session.declare_subscriber(
                keys.VEHICLE_ADVISORY.wildcard(site=site), self._on_advisory
            )
        )
        self._declared.add(declare_stats_queryable(self.session, site, self.counters))
        self._declared.add(declare_alive(self.session, site, SERVICE, cfg.instance))
        try:
            self._epoch = await asyncio.to_thread(self._first_epoch)
            feed = SpatFeed(
                controllers_from_scenario(self.scenario, cfg.spat_refresh_s),
                cfg.spat_refresh_s,
                self._epoch,
            )
            running = _Running(feed, _PaceClock(self._epoch, cfg.speed), stop)
            self.ready.set()
            log.info(
                "simulating %s on site %s: driver %s, speed x%g, %s, from t = %.1f s",
                self.scenario.name,
                site,
                cfg.driver,
                cfg.speed,
                "looping" if cfg.loop else "once",
                self._epoch,
            )
            await self._loops(running)
        finally:
            for vehicle_id in list(self._tokens):
                self._leave(vehicle_id, "the simulation stopped")
            self._declared.close()
            log.info(
                "simulator stopped at t = %.1f s after %d loop(s)", self.stats.t_s, self.stats.loops
            )

    async def _loops(self, running: _Running) -> None:
        cfg, dt, stop = self.config, self.config.dt_s, running.stop
        duration = self.scenario.duration_s
        step = 0  # steps since the current epoch
        loop = 0
        while not stop.is_set():
            loop += 1
            self.stats.loops = loop
            log.info("loop %d starts at t = %.1f s", loop, self._epoch)
            pending = sorted(self.scenario.vehicles, key=lambda v: v.start_time_s)
            while not stop.is_set():
                u = step * dt  # scenario time
                await self._step(running, u, pending, loop)
                step += 1
                self.stats.steps += 1
                done = not pending and not self._vehicles
                if u + dt >= duration - 1e-9 or done:
                    break
            if stop.is_set():
                return  # run() takes the vehicles off the road
            for vehicle_id in list(self._tokens):
                self._leave(vehicle_id, "the loop ended")
            if not cfg.loop:
                return
            t_end = self._epoch + step * dt
            nxt = epoch_after(t_end, self.cycle_s)
            while not stop.is_set() and self._epoch + step * dt < nxt - 1e-9:
                await self._step(running, step * dt, [], loop)
                step += 1
                self.stats.steps += 1
            self._epoch = nxt
            step = 0
            running.feed.set_epoch(nxt, 0.0)

    async def _step(
        self, running: _Running, u: float, pending: list[VehicleSpec], loop: int
    ) -> None:
        t = self._epoch + u
        self.stats.t_s = t
        await self._sleep_until(running, t)
        for update in running.feed.updates(u):
            self._put(update)
        while pending and pending[0].start_time_s <= u + 1e-9:
            self._enter(pending.pop(0), u, loop)
        vehicles = list(self._vehicles.values())
        for vehicle in vehicles:
            self._publish_arrivals(vehicle, u)  # latencies of a step or more
            vehicle.sense()
        self._deliver_advisories(running.clock, u)
        for vehicle in vehicles:
            vehicle.act()
            vehicle.forget_old_fixes(u)
        if self.latency_s < self.config.dt_s:
            await self._sleep_until(running, t + self.latency_s)
            for vehicle in vehicles:
                self._publish_arrivals(vehicle, u + self.latency_s)
        for vehicle in vehicles:
            if vehicle.finished:
                self._leave(vehicle.id, "it reached the road end")


def start_simulation(
    session: zenoh.Session, scenario: Scenario, config: LiveConfig | None = None
) -> tuple[Simulation, BackgroundService]:
    """Run a `Simulation` on `session` in a background thread (`BackgroundService.stop()`
    ends it); returns once it publishes."""
    sim = Simulation(session, scenario, config or LiveConfig())
    runner = BackgroundService(sim.run, "simulator").start()
    while not sim.ready.wait(0.05):
        if not runner.running:
            runner.stop()  # re-raises what went wrong
            raise RuntimeError("the simulator stopped before it started")
    return sim, runner
