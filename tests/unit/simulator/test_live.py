"""`tla simulate`'s engine in this process (`simulator.live`), against the real active map and
advisory on one Zenoh session: what it publishes, in what order, looping, pacing, stopping."""

import queue
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
import zenoh

from services.common.zenoh_setup import ZenohSettings
from services.contract import decode, keys
from services.contract.models import GpsSample, SpatUpdate
from services.contract.scenario import Scenario, parse_scenario
from simulator.live import LiveConfig, start_simulation
from simulator.lockstep import EmbeddedServices, free_loopback_endpoint, open_session
from simulator.metrics import summarize
from simulator.runner import run_scenario

pytestmark = pytest.mark.zenoh

SITE = "live"


@dataclass
class Site:
    session: zenoh.Session
    services: EmbeddedServices
    seen: "queue.Queue[tuple[str, bytes, str]]"


def short_road() -> Scenario:
    return parse_scenario(
        {
            "name": "short",
            "origin": {"lat": 45.0, "lon": 9.0},
            "road": {"id": "r", "length_m": 300.0, "heading_deg": 90.0,
                     "speed_limit_kmh": 50.0, "min_speed_kmh": 10.0},
            "signals": [{"id": "A", "s_m": 150.0, "cycle_s": 30.0, "offset_s": 0.0,
                         "phases": [{"state": "green", "duration_s": 12.0},
                                    {"state": "red", "duration_s": 18.0}]}],
            "friction": [{"from_m": 0.0, "to_m": 300.0, "mu": 0.9}],
            "vehicles": [{"id": "v1", "start_s_m": 0.0, "start_time_s": 0.0, "v0_kmh": 40.0},
                         {"id": "v2", "start_s_m": 0.0, "start_time_s": 2.0, "v0_kmh": 45.0}],
            "duration_s": 60.0,
            "network": {"latency_ms": 10.0, "loss": 0.0},
        }
    )  # fmt: skip


@pytest.fixture
def site() -> Iterator[Site]:
    session = open_session(ZenohSettings(listen=[free_loopback_endpoint()]))
    services = EmbeddedServices(session, short_road(), SITE)
    seen: queue.Queue[tuple[str, bytes, str]] = queue.Queue()

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if keys.SPAT_INGEST.matches(key) or keys.VEHICLE_GPS.matches(key):
            seen.put((key, sample.payload.to_bytes(), str(sample.encoding)))

    # One subscriber for both, so that the order of publication is the order received (two
    # subscribers' callbacks run on two threads).
    subs = [session.declare_subscriber(keys.site_root(SITE), on_sample)]
    services.start("mtla")
    try:
        yield Site(session, services, seen)
    finally:
        services.stop()
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        session.close()  # type: ignore[no-untyped-call]


def drain(seen: "queue.Queue[tuple[str, bytes, str]]") -> list[tuple[str, bytes, str]]:
    out = []
    while not seen.empty():
        out.append(seen.get_nowait())
    return out


def alive_vehicles(session: zenoh.Session) -> set[str]:
    replies = session.liveliness().get(keys.ALIVE_VEHICLE.wildcard(site=SITE), timeout=1.0)
    return {str(r.ok.key_expr).rsplit("/", 1)[1] for r in replies if r.ok is not None}


def test_loops_publish_spat_before_fixes_and_the_clock_only_increases(site: Site) -> None:
    scen = short_road()
    sim, runner = start_simulation(
        site.session, scen, LiveConfig(site=SITE, speed=100.0, loop=True)
    )
    try:
        deadline = time.monotonic() + 10.0
        while sim.stats.loops < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert sim.stats.loops >= 3
    finally:
        runner.stop()
    assert alive_vehicles(site.session) == set()  # every token went with the simulator
    spat_t: dict[str, float] = {}
    last_spat = -1.0
    gps_t: dict[str, float] = {}
    for key, payload, encoding in drain(site.seen):
        if keys.SPAT_INGEST.matches(key):
            update = decode(SpatUpdate, payload, encoding)
            assert update.timestamp > spat_t.get(update.signal_id, -1.0)  # never older
            assert update.plan == scen.signals[0].plan()  # loops start on whole cycles
            spat_t[update.signal_id] = last_spat = update.timestamp
        else:
            fix = decode(GpsSample, payload, encoding)
            assert fix.timestamp > gps_t.get(fix.vehicle_id, -1.0)
            assert last_spat >= fix.timestamp - 1.0 - 1e-9  # SPaT at most a refresh older
            gps_t[fix.vehicle_id] = fix.timestamp
    trips = sim.stats.trips
    done = [t for t in trips if t.reached_end]
    assert {t.vehicle_id for t in done} == {"v1", "v2"} and {t.loop for t in done} >= {1, 2}
    starts = sorted({t.entered_s for t in trips if t.vehicle_id == "v1"})
    assert starts[:3] == [0.0, 60.0, 120.0]  # next multiple of 30 s after both left (~48 s)
    assert sim.stats.advisories_used > 0 and sim.stats.lag_resets == 0
    # The advised vehicles drive about as in process. Not exactly: in real time an advice is
    # followed when it arrives, and at x100 a step (1 ms of wall time) is about one round trip,
    # so a vehicle sometimes follows the previous advice for a step.
    ref = summarize(run_scenario(scen, ["mtla"]))["mtla"]["vehicles"]
    for trip in done:
        spec = next(v for v in scen.vehicles if v.id == trip.vehicle_id)
        expected = spec.start_time_s + ref[trip.vehicle_id]["travel_time_s"]
        assert abs((trip.left_s - (trip.entered_s - spec.start_time_s)) - expected) < 1.5


def test_real_time_pacing_and_a_second_simulator_starts_after_the_site_clock(
    site: Site,
) -> None:
    scen = short_road()
    sim, runner = start_simulation(site.session, scen, LiveConfig(site=SITE, speed=20.0))
    t0 = time.monotonic()
    time.sleep(1.0)
    simulated = sim.stats.t_s
    elapsed = time.monotonic() - t0
    assert 20.0 * elapsed - 4.0 <= simulated <= 20.0 * elapsed + 1.0
    assert alive_vehicles(site.session) >= {"v1"}
    runner.stop()
    # A simulator that joins a site with signal data starts after it, on a whole cycle.
    sim2, runner2 = start_simulation(site.session, scen, LiveConfig(site=SITE, speed=100.0))
    time.sleep(0.3)
    runner2.stop()
    entered = {t.entered_s for t in sim2.stats.trips}
    assert entered, "no vehicle entered the second simulation"
    assert min(entered) % 30.0 == 0.0 and min(entered) > simulated


def test_bad_configurations_are_refused() -> None:
    with pytest.raises(ValueError, match="speed"):
        LiveConfig(speed=0.0)
    with pytest.raises(ValueError, match="driver"):
        LiveConfig(driver="robot")
    with pytest.raises(ValueError, match="dt_s"):
        LiveConfig(dt_s=2.0)
