"""Lock-step runs through the real services, in this process (`simulator.lockstep`): the same
scenario through Zenoh must give the in-process result (paper road: same stops, energy within
1 %), whatever the link does, for every vehicle, and misses must be counted."""

import json
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh

from services.activemap.core import ActiveMap
from services.activemap.service import ActiveMapService
from services.activemap.store import MEMORY, MapStore
from services.advisory.site_map import SiteMap
from services.common.counters import Counters
from services.common.runner import BackgroundService
from services.common.zenoh_io import declare_alive
from services.common.zenoh_setup import ZenohSettings
from services.contract import encode, keys
from services.contract.models import Advisory, GpsSample
from services.contract.scenario import Scenario, parse_scenario
from simulator.lockstep import (
    ZenohRunOptions,
    advised_via_zenoh,
    epoch_for,
    free_loopback_endpoint,
    open_session,
    run_via_zenoh,
    zenoh_summary,
)
from simulator.metrics import summarize
from simulator.runner import RunConfig, ScenarioRun, run_scenario
from simulator.zenoh_edge import LockstepBus, LockstepError

from .conftest import ScenarioFactory

pytestmark = pytest.mark.zenoh

COMPARED = ("stops", "stop_signals", "red_crossings", "yellow_crossings", "reached_end")


def same_outcome(a: dict[str, Any], b: dict[str, Any], energy_rel: float = 0.01) -> None:
    """The equivalence the lock-step promises: same stops and crossings, energy within 1 %."""
    for key in COMPARED:
        assert a[key] == b[key], key
    assert [(c["signal"], c["colour"]) for c in a["crossings"]] == [
        (c["signal"], c["colour"]) for c in b["crossings"]
    ]
    ea, eb = a["energy_kwh_per_100km"], b["energy_kwh_per_100km"]
    assert abs(ea - eb) <= energy_rel * eb, (ea, eb)
    if b["travel_time_s"] is not None:
        assert abs(a["travel_time_s"] - b["travel_time_s"]) < 0.5


def largest_gap(a: ScenarioRun, b: ScenarioRun, driver: str) -> float:
    """Largest difference of speed between the two runs' traces, m/s."""
    gap = 0.0
    for ra, rb in zip(a.runs[driver], b.runs[driver], strict=True):
        va, vb = ra.array("v_mps"), rb.array("v_mps")
        assert va.shape == vb.shape
        gap = max(gap, float(np.abs(va - vb).max()))
    return gap


def test_the_paper_road_through_zenoh_is_the_in_process_run(paper_scenario: Scenario) -> None:
    t0 = time.perf_counter()
    zrun = run_via_zenoh(paper_scenario, ["baseline", "mtla"])
    wall = time.perf_counter() - t0
    local = run_scenario(paper_scenario, ["baseline", "mtla"])
    via, ref = summarize(zrun.result), summarize(local)
    for driver in ("baseline", "mtla"):
        same_outcome(via[driver], ref[driver])
    assert via["mtla"]["stops"] == 0 and ref["mtla"]["stops"] == 0
    assert via["mtla"]["link"] == ref["mtla"]["link"]  # the same messages were lost
    assert via["mtla"]["advice"]["delivered"] == ref["mtla"]["advice"]["delivered"]
    gap = largest_gap(zrun.result, local, "mtla")
    assert gap < 1e-3
    z = zenoh_summary(zrun)
    assert z["baseline"] == {"via_zenoh": False}
    stats = z["mtla"]["zenoh"]
    assert stats["misses"] == 0 and stats["late"] == 0 and stats["wrong_mode"] == 0
    assert stats["fixes"] == stats["advisories"] == ref["mtla"]["advice"]["samples_at_edge"]
    assert stats["spat_unanswered"] == 0 and stats["epochs_s"] == [0.0]
    print(
        f"\npaper road via Zenoh: {stats['steps']} steps in {stats['wall_s']:.2f} s "
        f"({stats['steps_per_s']:.0f} steps/s, run {wall:.2f} s with service start-up), "
        f"round trip p50 {stats['round_trip_ms']['p50']:.2f} ms; largest speed gap {gap:.1e} m/s; "
        f"energy {via['mtla']['energy_kwh_per_100km']:.6f} vs "
        f"{ref['mtla']['energy_kwh_per_100km']:.6f} kWh/100 km"
    )


def test_the_paper_road_with_nmpc_through_zenoh_is_the_in_process_run(
    paper_scenario: Scenario,
) -> None:
    """The NMPC advisory (CasADi solver built in the service) and the NMPC follower fed from
    the Advisory's profile drive as the in-process NMPC driver does."""
    zrun = run_via_zenoh(paper_scenario, ["nmpc"])
    local = run_scenario(paper_scenario, ["nmpc"])
    via, ref = summarize(zrun.result)["nmpc"], summarize(local)["nmpc"]
    # The solver has a wall-clock deadline (20 ms): on busy cores a decision that misses it falls
    # back to the MTLA reference, in process or in the service, so the traces may part; the
    # outcome is what must agree.
    same_outcome(via, ref)
    assert via["stops"] == 0
    assert zenoh_summary(zrun)["nmpc"]["zenoh"]["advisory_mode"] == "nmpc"
    gap = largest_gap(zrun.result, local, "nmpc")
    print(
        f"\nNMPC paper road via Zenoh: largest speed gap {gap:.1e} m/s, energy "
        f"{via['energy_kwh_per_100km']:.6f} vs {ref['energy_kwh_per_100km']:.6f} kWh/100 km"
    )


def test_a_slow_lossy_link_stays_in_simulated_time(make_one_light: ScenarioFactory) -> None:
    """Latency longer than a step (fixes arrive two steps later) and 5 % loss each way."""
    scen = make_one_light(
        [("green", 20.0), ("red", 25.0)],
        offset_s=8.0,
        duration_s=60.0,
        network={"latency_ms": 150.0, "loss": 0.05},
    )
    config = RunConfig(seed=3)
    zrun = run_via_zenoh(scen, ["mtla"], config)
    local = run_scenario(scen, ["mtla"], config)
    via, ref = summarize(zrun.result)["mtla"], summarize(local)["mtla"]
    same_outcome(via, ref)
    assert via["link"] == ref["link"] and ref["link"]["uplink_lost"] > 0
    assert largest_gap(zrun.result, local, "mtla") < 1e-3
    assert zenoh_summary(zrun)["mtla"]["zenoh"]["misses"] == 0


def two_vehicles() -> Scenario:
    return parse_scenario(
        {
            "name": "two",
            "origin": {"lat": 45.0, "lon": 9.0},
            "road": {"id": "r", "length_m": 500.0, "heading_deg": 30.0,
                     "speed_limit_kmh": 50.0, "min_speed_kmh": 10.0},
            "signals": [
                {"id": "A", "s_m": 200.0, "cycle_s": 40.0, "offset_s": 5.0,
                 "phases": [{"state": "green", "duration_s": 18.0},
                            {"state": "yellow", "duration_s": 3.0},
                            {"state": "red", "duration_s": 19.0}]},
                {"id": "B", "s_m": 420.0, "cycle_s": 60.0, "offset_s": 0.0,
                 "phases": [{"state": "red", "duration_s": 25.0},
                            {"state": "green", "duration_s": 35.0}]},
            ],
            "friction": [{"from_m": 0.0, "to_m": 500.0, "mu": 0.9}],
            "vehicles": [
                {"id": "v1", "start_s_m": 0.0, "start_time_s": 0.0, "v0_kmh": 40.0},
                {"id": "v2", "start_s_m": 50.0, "start_time_s": 12.35, "v0_kmh": 30.0},
            ],
            "duration_s": 90.0,
            "network": {"latency_ms": 10.0, "loss": 0.0},
        }
    )  # fmt: skip


def test_each_step_waits_until_the_advisory_has_the_signal_data(
    make_one_light: ScenarioFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The advisory applies map updates on its own thread; slowed down (2 ms per update), it
    would decide on old signal data if the simulator only waited for the active map."""
    original = SiteMap.update

    def slow_update(self: SiteMap, message: Any) -> None:
        time.sleep(0.002)
        original(self, message)

    monkeypatch.setattr(SiteMap, "update", slow_update)
    scen = make_one_light([("green", 20.0), ("red", 25.0)], offset_s=8.0, duration_s=40.0)
    zrun = run_via_zenoh(scen, ["mtla"])
    local = run_scenario(scen, ["mtla"])
    same_outcome(summarize(zrun.result)["mtla"], summarize(local)["mtla"])
    assert largest_gap(zrun.result, local, "mtla") < 1e-3
    z = zenoh_summary(zrun)["mtla"]["zenoh"]
    assert z["misses"] == 0 and z["spat_unanswered"] == 0


def test_every_vehicle_runs_in_its_own_epoch_on_the_same_services() -> None:
    scen = two_vehicles()
    zrun = run_via_zenoh(scen, ["mtla"])
    local = run_scenario(scen, ["mtla"])
    epochs = zrun.epochs["mtla"]
    assert epochs[0] == 0.0 and epochs[1] > 0.0 and epochs[1] % 120.0 == 0.0  # lcm(40, 60)
    # The second run starts after every time the first one published.
    assert epochs[1] + 12.35 > zrun.result.runs["mtla"][0].columns["t_s"][-1]  # type: ignore[operator]
    via, ref = summarize(zrun.result)["mtla"], summarize(local)["mtla"]
    for vid in ("v1", "v2"):
        same_outcome(via["vehicles"][vid], ref["vehicles"][vid])
    assert largest_gap(zrun.result, local, "mtla") < 1e-3
    # Times in the outputs are scenario times, as in process.
    assert zrun.result.runs["mtla"][1].columns["t_s"][0] == 12.35


def test_epochs() -> None:
    spec = two_vehicles().vehicles[1]
    assert epoch_for(None, spec, 120.0) == 0.0
    assert epoch_for(80.0, spec, 120.0) == 120.0
    assert epoch_for(130.0, spec, 120.0) == 120.0  # 120 + 12.35 > 131
    assert epoch_for(140.0, spec, 120.0) == 240.0
    assert epoch_for(140.0, spec, None) == pytest.approx(128.65)


def test_a_fixed_mode_refuses_the_other_advised_driver() -> None:
    assert advised_via_zenoh(["baseline", "mtla", "nmpc"], None) == ["mtla", "nmpc"]
    assert advised_via_zenoh(["baseline", "nmpc"], "nmpc") == ["nmpc"]
    with pytest.raises(ValueError, match="nmpc"):
        advised_via_zenoh(["mtla", "nmpc"], "mtla")


@pytest.fixture
def peer() -> Iterator[tuple[zenoh.Session, str]]:
    endpoint = free_loopback_endpoint()
    session = open_session(ZenohSettings(listen=[endpoint]))
    try:
        yield session, endpoint
    finally:
        session.close()


def test_connected_without_services_fails_clearly(
    peer: tuple[zenoh.Session, str], make_one_light: ScenarioFactory
) -> None:
    _, endpoint = peer
    options = ZenohRunOptions(
        site="nobody", connect=ZenohSettings(connect=[endpoint]), ready_timeout_s=0.3
    )
    with pytest.raises(LockstepError, match="no activemap and no advisory alive on site 'nobody'"):
        run_via_zenoh(make_one_light([("green", 10.0), ("red", 10.0)]), ["mtla"], options=options)


def test_fixes_nobody_answers_are_counted_as_misses(
    peer: tuple[zenoh.Session, str], make_one_light: ScenarioFactory
) -> None:
    """An active map, a token that claims an advisory, and no advisory: every fix misses its
    deadline, the driver gets no advice and drives like driver 1."""
    session, endpoint = peer
    scen = make_one_light([("green", 30.0), ("red", 30.0)], duration_s=3.0)
    amap = ActiveMapService(
        session, ActiveMap.from_scenario(scen), MapStore(MEMORY), site="deaf", instance="m"
    )
    with BackgroundService(amap.run, "activemap"):
        assert amap.ready.wait(5.0)
        token = declare_alive(session, "deaf", "advisory", "ghost")
        try:
            options = ZenohRunOptions(
                site="deaf", connect=ZenohSettings(connect=[endpoint]), deadline_s=0.01
            )
            zrun = run_via_zenoh(scen, ["mtla"], options=options)
        finally:
            token.undeclare()  # type: ignore[no-untyped-call]
    z = zenoh_summary(zrun)["mtla"]["zenoh"]
    assert z["services"] == "connected" and z["advisory_mode"] == "mtla"
    assert z["fixes"] == 29 and z["misses"] == 29 and z["advisories"] == 0
    run = zrun.result.runs["mtla"][0]
    assert run.advices_delivered == 0 and set(run.columns["warning"]) == {"none"}


def test_a_site_whose_clock_is_ahead_of_the_run_is_refused(
    peer: tuple[zenoh.Session, str], make_one_light: ScenarioFactory
) -> None:
    """Another vehicle's fix at t = 1000 s moved the active map's clock: a run from t = 0 would
    only get stale signal data, so it stops at once and says why."""
    session, endpoint = peer
    scen = make_one_light([("green", 30.0), ("red", 30.0)], duration_s=3.0)
    amap = ActiveMapService(
        session, ActiveMap.from_scenario(scen), MapStore(MEMORY), site="ahead", instance="m"
    )
    with BackgroundService(amap.run, "activemap"):
        assert amap.ready.wait(5.0)
        fix = GpsSample(vehicle_id="other", timestamp=1000.0, lat=45.0, lon=9.0, heading_deg=90.0)
        payload, encoding = encode(fix)
        session.put(keys.VEHICLE_GPS.key(site="ahead", vehicle="other"), payload, encoding=encoding)
        deadline = time.monotonic() + 5.0
        while amap.core.now != 1000.0 and time.monotonic() < deadline:
            time.sleep(0.01)
        token = declare_alive(session, "ahead", "advisory", "ghost")
        try:
            options = ZenohRunOptions(site="ahead", connect=ZenohSettings(connect=[endpoint]))
            with pytest.raises(LockstepError, match="calls the fresh SPaT of TL stale"):
                run_via_zenoh(scen, ["mtla"], options=options)
        finally:
            token.undeclare()  # type: ignore[no-untyped-call]


def test_the_bus_keeps_only_valid_advisories_of_vehicles_on_the_road(
    peer: tuple[zenoh.Session, str],
) -> None:
    session, _ = peer
    counters = Counters("simulator", "t")
    bus = LockstepBus(session, "bus", counters)
    try:
        token = bus.enter("ego")
        key = keys.VEHICLE_ADVISORY.key(site="bus", vehicle="ego")
        doc = {
            "vehicle_id": "ego", "timestamp": 1.0, "sample_timestamp": 1.0, "warning": "red",
            "reason": "ok", "mode": "mtla", "compute_ms": 0.1,
        }  # fmt: skip
        session.put(key, b"{not json", encoding="application/json")
        session.put(key, json.dumps({**doc, "vehicle_id": "other"}), encoding="application/json")
        payload, encoding = encode(Advisory.model_validate({**doc, "sample_timestamp": 2.0}))
        session.put(keys.VEHICLE_ADVISORY.key(site="bus", vehicle="ghost"), payload.replace(
            b'"ego"', b'"ghost"'), encoding=encoding)  # fmt: skip
        payload, encoding = encode(Advisory.model_validate(doc))
        session.put(key, payload, encoding=encoding)
        got = bus.take("ego", [1.0], 2.0)
        assert list(got) == [1.0] and got[1.0].warning == "red"
        assert bus.take("ego", [3.0], 0.01) == {}  # never sent: a miss after the deadline
        deadline = time.monotonic() + 2.0
        while counters.rejected(keys.VEHICLE_ADVISORY.name) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert counters.rejected(keys.VEHICLE_ADVISORY.name, "bad-json") == 1
        assert counters.rejected(keys.VEHICLE_ADVISORY.name, "id-mismatch") == 1
        assert bus.take("ghost", [2.0], 0.01) == {}  # not on the road: not kept
        assert bus.leave("ego", token) == 0
        assert counters.accepted(keys.VEHICLE_ADVISORY.name) == 2  # ego's and ghost's
    finally:
        bus.close()
