"""Run a scenario in process: every (driver, vehicle) pair over the scenario's road and lights.

One control step of `dt_s` (default 0.1 s), in this order:
1. the sensors sample the true state (at their rates) and the samples go up the link;
2. the edge takes every message that has arrived (latency, loss) and answers each GPS fix with
   the driver's advice, which goes down the link;
3. the vehicle takes the advice that has arrived; the driver commands an acceleration;
4. the vehicle model advances one step (`simulator.vehicle`), the energy is integrated
   (`simulator.energy`), stop-line crossings (with the colour at the crossing instant), stops
   and the road end are detected inside the step.

Vehicles do not see each other (paper, hypothesis 5): each pair is an independent run. A run
ends when the front reaches the road end or at `duration_s`. Random numbers (sensor noise, link
loss, driver) come from generators seeded by (seed, vehicle id), so every driver meets the same
noise and the same lost messages, and a run is deterministic for a seed.

Where the advice is computed is the edge's business (`simulator.edge.VehicleEdge`): in process
by default, or through the real services when given an `edge_factory` (`tla scenario run
--via-zenoh`, `simulator.lockstep`); everything else, the link included, stays the same.

Trace rows (the CSV of SCENARIOS.md): row k holds the state at t_k (time, front abscissa,
speed, cumulative battery energy) and the step that starts there (acceleration held over
[t_k, t_k+dt), jerk (a_k - a_{k-1})/dt, warning, v_ref, a_ref, instantaneous battery power at
t_k, μ under the vehicle). The last row is the final state; its step fields repeat the last
step's (zero-order hold) with jerk 0.
"""

import math
import sys
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from services.contract.models import Road
from services.contract.scenario import Scenario, ScenarioError, VehicleSpec
from services.geometry.road import RoadGeometry, road_from_scenario
from simulator.drivers import (
    DRIVERS,
    Advice,
    Command,
    Driver,
    DriverContext,
    Observation,
    make_driver,
)
from simulator.edge import Edge, VehicleEdge, VehicleMessage
from simulator.energy import AecMeter, EnergyModel
from simulator.friction import FrictionMap
from simulator.link import Link, LinkStats
from simulator.sensors import SensorConfig, Sensors
from simulator.signals import FixedTimeController, controllers_from_scenario
from simulator.vehicle import G_MPS2, Longitudinal, VehicleState

STOP_SPEED_MPS = 0.1
"""Below this speed (after moving) the vehicle counts as stopped (SCENARIOS.md)."""
REARM_SPEED_MPS = 1.0
"""A new stop is counted only after the vehicle has exceeded this speed again (choice)."""
STOP_AT_LIGHT_M = 30.0
"""A stop within this distance before a stop line is attributed to that light (choice)."""
SPEED_TOL_MPS = 1e-6
"""Speeds within this of the limit do not count as speeding."""

EdgeFactory = Callable[[Driver, VehicleSpec, RoadGeometry], VehicleEdge]
"""Makes the edge of one advised (driver, vehicle) run (default: the in-process `Edge`)."""

COLUMNS = (
    "t_s",
    "s_m",
    "v_mps",
    "a_mps2",
    "jerk_mps3",
    "warning",
    "v_ref_mps",
    "a_ref_mps2",
    "power_kw",
    "energy_kwh",
    "mu",
)
"""CSV columns, exactly as SCENARIOS.md lists them."""


@dataclass(frozen=True)
class RunConfig:
    """How to run: control step (s), seed, sensors, SPaT refresh period (s), progress bar."""

    dt_s: float = 0.1
    seed: int = 0
    sensors: SensorConfig = field(default_factory=SensorConfig)
    spat_refresh_s: float = 1.0
    progress: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and 0.0 < self.dt_s <= 1.0):
            raise ValueError(f"dt_s must be in (0, 1] s, got {self.dt_s}")
        if not (math.isfinite(self.spat_refresh_s) and self.spat_refresh_s > 0.0):
            raise ValueError(f"spat_refresh_s must be > 0, got {self.spat_refresh_s}")


@dataclass(frozen=True)
class Crossing:
    """The front crossed a stop line at `t_s` while the light showed `colour`."""

    signal_id: str
    t_s: float
    colour: str


@dataclass(frozen=True)
class StopEvent:
    """The vehicle came below 0.1 m/s at `t_s`, front at `s_m` (before light `signal_id`)."""

    t_s: float
    s_m: float
    signal_id: str | None


@dataclass
class VehicleRun:
    """Everything one (driver, vehicle) run produced."""

    driver: str
    vehicle_id: str
    start_time_s: float
    start_s_m: float
    road_length_m: float
    columns: dict[str, list[float | str | None]]
    aec: list[float | None]
    reached_end: bool = False
    end_time_s: float | None = None
    stops: list[StopEvent] = field(default_factory=list)
    crossings: list[Crossing] = field(default_factory=list)
    guard_interventions: list[tuple[float, str]] = field(default_factory=list)
    compute_ms: list[float] = field(default_factory=list)
    battery_j: float = 0.0
    motor_j: float = 0.0
    friction_brake_j: float = 0.0
    speeding_s: float = 0.0
    friction_limited_steps: int = 0
    max_friction_use: float = 0.0
    uplink: LinkStats = field(default_factory=LinkStats)
    downlink: LinkStats = field(default_factory=LinkStats)
    edge_samples: int = 0
    edge_off_road: int = 0
    advices_delivered: int = 0

    @property
    def distance_m(self) -> float:
        """Distance driven by the front, m."""
        s = self.columns["s_m"]
        return float(s[-1]) - float(s[0]) if s else 0.0  # type: ignore[arg-type]

    def array(self, name: str) -> np.ndarray:
        """A numeric column as a float array (None -> nan)."""
        return np.array([math.nan if x is None else x for x in self.columns[name]], dtype=float)


@dataclass
class ScenarioRun:
    """All runs of a scenario: `runs[driver]` lists one `VehicleRun` per vehicle."""

    scenario: Scenario
    config: RunConfig
    road: Road
    signals: tuple[FixedTimeController, ...]
    runs: dict[str, list[VehicleRun]]


def _rng_for(seed: int, vehicle_id: str) -> list[np.random.Generator]:
    ss = np.random.SeedSequence([seed, zlib.crc32(vehicle_id.encode("utf-8"))])
    return [np.random.default_rng(s) for s in ss.spawn(4)]


def _crossing_dt(gap_m: float, v_mps: float, a_mps2: float) -> float:
    """Time to cover `gap_m` from `v_mps` at constant `a_mps2` (stable form of the root)."""
    disc = max(v_mps * v_mps + 2.0 * a_mps2 * gap_m, 0.0)
    den = v_mps + math.sqrt(disc)
    return 2.0 * gap_m / den if den > 0.0 else 0.0


def check_runnable(scenario: Scenario, drivers: Sequence[str]) -> None:
    """Refuse, before anything runs, what the scenario model alone cannot: unknown drivers
    and vehicles entering after the end of the scenario (ScenarioError / KeyError)."""
    problems = []
    for k, veh in enumerate(scenario.vehicles):
        if veh.start_time_s >= scenario.duration_s:
            problems.append(
                f"vehicles[{k}].start_time_s: {veh.start_time_s} s is not before duration_s "
                f"{scenario.duration_s} s"
            )
    if problems:
        raise ScenarioError("scenario cannot run:\n" + "\n".join(problems))
    for name in drivers:
        if name not in DRIVERS:
            raise KeyError(name)


def steps_for(scenario: Scenario, vehicle: VehicleSpec, dt_s: float) -> int:
    """Largest number of control steps of one vehicle's run."""
    return max(1, math.ceil((scenario.duration_s - vehicle.start_time_s) / dt_s - 1e-9))


def run_vehicle(
    scenario: Scenario,
    driver: Driver,
    vehicle: VehicleSpec,
    config: RunConfig,
    *,
    road: Road | None = None,
    on_steps: Callable[[int], None] | None = None,
    edge_factory: EdgeFactory | None = None,
) -> VehicleRun:
    """Run one vehicle with one driver over the scenario (see the module docstring).

    `edge_factory` makes the edge of an advised driver (default: the in-process `Edge`); the
    edge is closed when the run ends normally (its maker closes it on an error).
    """
    road = road or road_from_scenario(scenario)
    geometry = RoadGeometry.from_road(road)
    signals = controllers_from_scenario(scenario, config.spat_refresh_s)
    fmap = FrictionMap(scenario)
    model = scenario.vehicle_model
    dyn = Longitudinal(model)
    energy = EnergyModel(model)
    dt = config.dt_s
    rng_sensors, rng_up, rng_down, rng_driver = _rng_for(config.seed, vehicle.id)
    ctx = DriverContext(
        scenario=scenario,
        vehicle=vehicle,
        model=model,
        road=road,
        signals=signals,
        friction=fmap,
        friction_profile=fmap.to_profile(),
        dt_s=dt,
        rng=rng_driver,
    )
    driver.reset(ctx)
    sensors = Sensors(
        config.sensors, vehicle.id, geometry=geometry, energy=energy, dt_s=dt, rng=rng_sensors
    )
    latency = scenario.network.latency_ms / 1e3
    uplink: Link[VehicleMessage] = Link(latency, scenario.network.loss, rng_up)
    downlink: Link[Advice] = Link(latency, scenario.network.loss, rng_down)
    edge: VehicleEdge = (
        edge_factory(driver, vehicle, geometry)
        if edge_factory is not None and driver.advised
        else Edge(driver, geometry)
    )

    out = VehicleRun(
        driver=driver.name,
        vehicle_id=vehicle.id,
        start_time_s=vehicle.start_time_s,
        start_s_m=vehicle.start_s_m,
        road_length_m=road.length_m,
        columns={c: [] for c in COLUMNS},
        aec=[],
    )
    cols = out.columns
    aec = AecMeter()
    length = road.length_m
    lines = [(c.signal_id, c.s_m, c) for c in signals]
    state = VehicleState(vehicle.start_time_s, vehicle.start_s_m, vehicle.v0_kmh / 3.6)
    armed = state.v_mps > STOP_SPEED_MPS
    a_prev, force_prev = 0.0, 0.0
    advice: Advice | None = None
    n_steps = steps_for(scenario, vehicle, dt)
    grip_unit = model.mass_kg * G_MPS2
    energy_j = 0.0
    pending = 0

    def add_row(
        st: VehicleState, cmd: Command, *, a: float, jerk: float, force: float, mu: float
    ) -> None:
        wheel = force * st.v_mps
        split = energy.split(wheel)
        cols["t_s"].append(st.t_s)
        cols["s_m"].append(st.s_m)
        cols["v_mps"].append(st.v_mps)
        cols["a_mps2"].append(a)
        cols["jerk_mps3"].append(jerk)
        cols["warning"].append(cmd.warning)
        cols["v_ref_mps"].append(cmd.v_ref_mps)
        cols["a_ref_mps2"].append(cmd.a_ref_mps2)
        cols["power_kw"].append(split.battery_w / 1e3)
        cols["energy_kwh"].append(energy_j / 3.6e6)
        cols["mu"].append(mu)
        out.aec.append(
            aec.update(split.motor_w, st.t_s - vehicle.start_time_s, st.s_m - vehicle.start_s_m)
        )

    last = None
    for k in range(n_steps):
        mu = fmap.mu_at(state.s_m)
        # 1. sensors -> uplink
        batch = sensors.sample(
            k, state.t_s, s_m=state.s_m, v_mps=state.v_mps, a_mps2=a_prev, force_n=force_prev, mu=mu
        )
        if driver.advised:
            for msg in (batch.can, batch.tyre, batch.gps):
                if msg is not None:
                    uplink.send(state.t_s, msg)
            # 2. edge answers what arrived; 3. the vehicle takes the advice that arrived
            for left_at, adv in edge.exchange(state.t_s, uplink.receive(state.t_s)):
                downlink.send(left_at, adv)
            for _, adv in downlink.receive(state.t_s):
                advice = adv
                out.advices_delivered += 1
        cmd = driver.command(Observation(state.t_s, state.s_m, state.v_mps, a_prev, mu, advice))
        if cmd.guard_signal is not None:
            out.guard_interventions.append((state.t_s, cmd.guard_signal))
        # 4. vehicle step
        res = dyn.step(state, cmd.accel_mps2, dt, mu)
        a = res.a_mps2
        jerk = (a - a_prev) / dt if k > 0 else 0.0
        add_row(state, cmd, a=a, jerk=jerk, force=res.force_n, mu=mu)
        step_e = energy.step_energy(state.v_mps, a, res.moving_s, dt, dyn.force_for)
        energy_j += step_e.battery_j
        out.motor_j += step_e.motor_j
        out.friction_brake_j += step_e.friction_brake_j
        if res.friction_limited:
            out.friction_limited_steps += 1
        if mu > 0.0:
            out.max_friction_use = max(
                out.max_friction_use, abs(res.requested_force_n) / (mu * grip_unit)
            )
        new = VehicleState(vehicle.start_time_s + (k + 1) * dt, res.state.s_m, res.state.v_mps)
        limit = road.limit_at(state.s_m)
        if max(state.v_mps, new.v_mps) > limit + SPEED_TOL_MPS:
            out.speeding_s += dt
        for sid, s_line, ctrl in lines:
            if state.s_m < s_line <= new.s_m:
                tc = state.t_s + _crossing_dt(s_line - state.s_m, state.v_mps, a)
                out.crossings.append(Crossing(sid, tc, ctrl.colour_at(tc)))
        if new.v_mps < STOP_SPEED_MPS and armed:
            armed = False
            near = next(
                (sid for sid, s_line, _ in lines if 0.0 <= s_line - new.s_m <= STOP_AT_LIGHT_M),
                None,
            )
            out.stops.append(StopEvent(new.t_s, new.s_m, near))
        elif new.v_mps > REARM_SPEED_MPS:
            armed = True
        last = (a, cmd)
        a_prev, force_prev = a, res.force_n
        pending += 1
        if on_steps is not None and pending >= 200:
            on_steps(pending)
            pending = 0
        if new.s_m >= length:
            out.reached_end = True
            out.end_time_s = state.t_s + _crossing_dt(length - state.s_m, state.v_mps, a)
            state = new
            break
        state = new
    if last is not None:
        a, cmd = last
        force_end = dyn.force_for(a, state.v_mps) if state.v_mps > 0.0 else 0.0
        add_row(state, cmd, a=a, jerk=0.0, force=force_end, mu=fmap.mu_at(state.s_m))
    edge.close()
    out.battery_j = energy_j
    out.compute_ms = edge.stats.compute_ms
    out.uplink, out.downlink = uplink.stats, downlink.stats
    out.edge_samples, out.edge_off_road = edge.stats.samples, edge.stats.off_road
    if on_steps is not None and pending:
        on_steps(pending)
    return out


def run_scenario(
    scenario: Scenario,
    drivers: Sequence[str],
    config: RunConfig | None = None,
    *,
    edge_factory: EdgeFactory | None = None,
    driver_factory: Callable[[str], Driver] = make_driver,
) -> ScenarioRun:
    """Run every vehicle of `scenario` with each driver named (registry names, in order).

    Raises ScenarioError or KeyError (unknown driver) before anything runs, and
    `DriverUnavailableError` if a driver's module cannot be loaded. `edge_factory` is passed to
    `run_vehicle`; `driver_factory` makes the drivers (default: the registry's).
    """
    config = config or RunConfig()
    check_runnable(scenario, drivers)
    road = road_from_scenario(scenario)
    made = {name: [driver_factory(name) for _ in scenario.vehicles] for name in drivers}
    total = sum(steps_for(scenario, v, config.dt_s) for v in scenario.vehicles) * len(drivers)
    runs: dict[str, list[VehicleRun]] = {}
    with tqdm(
        total=total,
        unit="step",
        file=sys.stderr,
        delay=2.0,
        disable=not config.progress,
        desc=scenario.name,
        leave=False,
    ) as bar:
        for name in drivers:
            runs[name] = [
                run_vehicle(
                    scenario,
                    drv,
                    veh,
                    config,
                    road=road,
                    on_steps=bar.update,
                    edge_factory=edge_factory,
                )
                for drv, veh in zip(made[name], scenario.vehicles, strict=True)
            ]
    return ScenarioRun(scenario, config, road, controllers_from_scenario(scenario), runs)
