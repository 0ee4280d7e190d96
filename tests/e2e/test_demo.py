"""`tla demo` as a subprocess: everything in one process, joined from outside.

A client using only `zenoh`/`json`/`pymap3d` (tests/e2e/outside.py) sees the simulated `ego`
vehicle's advisories, publishes GPS/CAN for a vehicle of its own (timestamped on the site clock,
read from ego's advisories) and gets one advisory per fix within 100 ms; the HMI answers over
HTTP; SIGINT stops everything with exit code 0.
"""

import json
import queue
import signal
import time
import urllib.request
from pathlib import Path

import pytest
import zenoh

from .outside import Process, Road, can, clean_env, free_port, gps, wait_until

pytestmark = pytest.mark.zenoh


def _client(endpoint: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def test_demo_serves_ego_and_outside_vehicles_and_stops_cleanly(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    http = f"127.0.0.1:{free_port()}"
    proc = Process(
        ["demo", "--listen", endpoint, "--http", http, "--speed", "2"], clean_env(tmp_path)
    )
    try:
        proc.wait_for_line("tla demo:", 30.0)
        session = _client(endpoint)
        got: queue.Queue[tuple[float, dict[str, object]]] = queue.Queue()
        sub = session.declare_subscriber(
            "tla/demo/vehicle/*/advisory",
            lambda s: got.put((time.monotonic(), json.loads(s.payload.to_bytes()))),
        )
        try:
            ego: list[dict[str, object]] = []

            def ego_advised() -> bool:
                while not got.empty():
                    _, doc = got.get()
                    if doc["vehicle_id"] == "ego":
                        ego.append(doc)
                return len(ego) >= 5

            wait_until(ego_advised, 30.0, "advisories for ego")
            assert all(doc["mode"] == "mtla" for doc in ego)
            assert any(doc["warning"] in ("green", "red") or doc["reason"] == "ok" for doc in ego)
            site_t = float(ego[-1]["sample_timestamp"])  # type: ignore[arg-type]

            road = Road.load()
            sent: dict[float, float] = {}
            for k in range(10):
                t = site_t + 0.1 * k
                lat, lon = road.latlon(100.0 + 1.0 * k)
                session.put("tla/demo/vehicle/outsider/can", json.dumps(can("outsider", t, 10.0)),
                            encoding="application/json")  # fmt: skip
                sent[round(t, 6)] = time.monotonic()
                session.put(
                    "tla/demo/vehicle/outsider/gps",
                    json.dumps(gps("outsider", lat, lon, t, heading=road.heading_deg, speed=10.0)),
                    encoding="application/json",
                )
                time.sleep(0.1)
            mine: dict[float, float] = {}
            deadline = time.monotonic() + 3.0
            while len(mine) < 10 and time.monotonic() < deadline:
                try:
                    received, doc = got.get(timeout=0.2)
                except queue.Empty:
                    continue
                if doc["vehicle_id"] == "outsider":
                    mine[round(float(doc["sample_timestamp"]), 6)] = received  # type: ignore[arg-type]
            assert sorted(mine) == sorted(sent), "one advisory per GPS fix"
            latencies = [(mine[t] - sent[t]) * 1e3 for t in sent]
            assert max(latencies) < 100.0, latencies

            with urllib.request.urlopen(f"http://{http}/healthz", timeout=5) as resp:
                assert resp.status == 200
            with urllib.request.urlopen(f"http://{http}/api/vehicles", timeout=5) as resp:
                ids = {v["vehicle_id"] for v in json.loads(resp.read())}
            assert {"ego", "outsider"} <= ids
        finally:
            sub.undeclare()
            session.close()
        assert proc.stop(signal.SIGINT) == 0
        assert proc.has_line("tla demo stopped")
    finally:
        if proc.running:
            proc.proc.kill()
