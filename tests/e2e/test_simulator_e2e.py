"""The simulator against the services in their own processes (`tla activemap`, `tla advisory`
on site `sim`, linked by the test's own Zenoh router on loopback):

- `tla scenario run --via-zenoh --connect`: the paper road through the processes gives the
  in-process summary (same stops, energy within 1 %), twice in a row on the same services
  (the second run in a later epoch of the site clock);
- `tla simulate`: at high speed it publishes SPaT, GPS and CAN that a raw Zenoh client
  receives, the advisory process answers its fixes, its vehicle holds a liveliness token, and
  SIGINT stops it with exit code 0.
"""

import json
import queue
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from scenarios import PAPER_CORRIDOR
from services.contract.scenario import load_scenario
from simulator.metrics import summarize
from simulator.runner import run_scenario

from .outside import Outside, Process, clean_env, free_port, wait_until

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]

SITE = "sim"


@dataclass
class Services:
    outside: Outside
    env: dict[str, str]
    processes: dict[str, Process]

    def tla(self, name: str, args: list[str]) -> Process:
        proc = Process([*args, "--connect", self.outside.endpoint], self.env)
        self.processes[name] = proc
        return proc


@pytest.fixture(scope="module")
def services(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Services]:
    outside = Outside(f"tcp/127.0.0.1:{free_port()}")
    outside.watch_advisories(SITE)
    env = clean_env(tmp_path_factory.mktemp("sim-e2e-data"))
    svc = Services(outside, env, {})
    try:
        svc.tla("map", ["activemap", "--map", str(PAPER_CORRIDOR), "--db", ":memory:",
                        "--site", SITE, "--instance", "map"])  # fmt: skip
        svc.tla("adv", ["advisory", "--site", SITE, "--instance", "adv"])
        for service, instance in (("activemap", "map"), ("advisory", "adv")):
            key = f"tla/{SITE}/alive/{service}/{instance}"
            wait_until(lambda key=key: key in outside.alive(SITE), 30.0, f"token {key}")
        for topic in ("gps", "can"):
            outside.wait_matching(f"tla/{SITE}/vehicle/probe/{topic}")
        yield svc
    finally:
        codes = {name: proc.stop() for name, proc in svc.processes.items()}
        outside.close()
    assert codes == dict.fromkeys(codes, 0), codes


@pytest.fixture(scope="module")
def in_process() -> dict[str, Any]:
    return summarize(run_scenario(load_scenario(PAPER_CORRIDOR), ["mtla"]))["mtla"]


def run_via_processes(svc: Services, out: Path) -> dict[str, Any]:
    proc = svc.tla(
        f"run-{out.name}",
        ["scenario", "run", str(PAPER_CORRIDOR), "--driver", "mtla", "--via-zenoh",
         "--site", SITE, "--out", str(out)],
    )  # fmt: skip
    code = proc.proc.wait(120)
    proc.stop()
    assert code == 0, "".join(proc.lines)
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())["mtla"]
    return summary


def test_the_paper_road_through_the_service_processes_is_the_in_process_run(
    services: Services, in_process: dict[str, Any], tmp_path: Path
) -> None:
    epochs = []
    for k in range(2):
        via = run_via_processes(services, tmp_path / f"run{k}")
        assert via["via_zenoh"] is True
        z = via["zenoh"]
        assert z["services"] == "connected" and z["site"] == SITE
        assert z["misses"] == 0 and z["late"] == 0 and z["spat_unanswered"] == 0
        assert z["fixes"] == z["advisories"] == in_process["advice"]["samples_at_edge"]
        assert via["stops"] == in_process["stops"] == 0
        assert via["stop_signals"] == in_process["stop_signals"]
        assert via["red_crossings"] == 0 and via["reached_end"]
        assert [c["signal"] for c in via["crossings"]] == ["TL1", "TL2", "TL3", "TL4"]
        e_via, e_ref = via["energy_kwh_per_100km"], in_process["energy_kwh_per_100km"]
        assert abs(e_via - e_ref) <= 0.01 * e_ref
        assert abs(via["travel_time_s"] - in_process["travel_time_s"]) < 0.5
        assert (tmp_path / f"run{k}" / "mtla.csv").exists()
        assert (tmp_path / f"run{k}" / "report.html").exists()
        epochs.append(z["epochs_s"][0])
        print(
            f"\nrun {k} through processes: epoch {z['epochs_s'][0]:g} s, "
            f"{z['steps_per_s']:.0f} steps/s, round trip p50 {z['round_trip_ms']['p50']:.2f} ms "
            f"p99 {z['round_trip_ms']['p99']:.2f} ms; energy {e_via:.6f} vs {e_ref:.6f} "
            f"kWh/100 km, travel {via['travel_time_s']:.3f} vs {in_process['travel_time_s']:.3f} s"
        )
    assert epochs[1] > epochs[0] and epochs[1] % 75.0 == 0.0  # later, on a whole cycle


def test_tla_simulate_publishes_is_answered_and_stops_on_sigint(services: Services) -> None:
    outside = services.outside
    seen: queue.Queue[tuple[str, dict[str, Any]]] = queue.Queue()

    def on_sample(sample: zenoh.Sample) -> None:
        seen.put((str(sample.key_expr), json.loads(sample.payload.to_bytes())))

    subs = [
        outside.session.declare_subscriber(f"tla/{SITE}/ingest/spat/*", on_sample),
        outside.session.declare_subscriber(f"tla/{SITE}/vehicle/ego/gps", on_sample),
        outside.session.declare_subscriber(f"tla/{SITE}/vehicle/ego/can", on_sample),
    ]
    while not outside.advisories.empty():
        outside.advisories.get_nowait()
    sim = services.tla(
        "simulate", ["simulate", "--site", SITE, "--speed", "40", "--instance", "e2e"]
    )
    try:
        sim.wait_for_line("vehicle ego entered the road", 30.0)
        wait_until(lambda: f"tla/{SITE}/alive/vehicle/ego" in outside.alive(SITE), 5.0, "ego")
        assert f"tla/{SITE}/alive/simulator/e2e" in outside.alive(SITE)
        time.sleep(2.5)  # about 100 simulated seconds
        assert sim.running, "".join(sim.lines)
        assert sim.stop() == 0, "".join(sim.lines)
    finally:
        sim.stop()
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
    wait_until(lambda: f"tla/{SITE}/alive/vehicle/ego" not in outside.alive(SITE), 5.0, "gone")
    got: dict[str, list[dict[str, Any]]] = {"spat": [], "gps": [], "can": []}
    while not seen.empty():
        key, doc = seen.get_nowait()
        got["spat" if "/ingest/spat/" in key else key.rsplit("/", 1)[1]].append(doc)
    assert {d["signal_id"] for d in got["spat"]} == {"TL1", "TL2", "TL3", "TL4"}
    assert len(got["gps"]) > 300 and len(got["can"]) > 300
    fixes = [d["timestamp"] for d in got["gps"]]
    assert fixes == sorted(fixes) and fixes[-1] - fixes[0] > 50.0
    assert fixes[0] < 1e5  # simulated seconds, not the wall clock
    answered = []
    while not outside.advisories.empty():
        _, key, doc = outside.advisories.get_nowait()
        if key == f"tla/{SITE}/vehicle/ego/advisory":
            answered.append(doc["sample_timestamp"])
    # At x40 a fix comes every 2.5 ms of wall time: the advisory's one-slot mailbox answers the
    # newest and drops the ones a newer fix superseded (counted by the service), by design.
    assert len(answered) > 0.5 * len(fixes) and set(answered) <= set(fixes)
    assert any("simulator stopped" in line for line in sim.lines)
