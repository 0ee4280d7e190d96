"""`tla bench activemap` (or `python -m services.activemap.bench`): speed of the active map.

Core (no Zenoh), each call timed on its own with `time.perf_counter_ns`:
- `spat`: accept a fixed-time SPaT update and compute every signal's state (four lights);
- `tyre`: map-match and add one tyre report;
- `profile`: build the road's friction profile with every one of its 150 cells reported.
Over Zenoh (two sessions in this process on loopback, the service on its own loop thread):
- `spat_to_state_ms`: from the put of a SPaT to the receipt of its `SignalState`;
- `get_map_ms`: one get on `tla/demo/map/**` (six replies).
"""

import json
import queue
import socket
import statistics
import time
from collections.abc import Callable
from typing import Any

import click
import zenoh

from scenarios import PAPER_CORRIDOR
from services.activemap.core import ActiveMap
from services.activemap.service import ActiveMapService
from services.activemap.store import MEMORY, MapStore
from services.common.runner import BackgroundService
from services.common.signal_timing import spat_from_plan
from services.common.zenoh_io import put_model
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import TyreSample, keys
from services.contract.scenario import load_scenario
from services.geometry import RoadGeometry, road_from_scenario


def _summary(durations_ns: list[int], scale: float = 1e3) -> dict[str, float]:
    """p50, p99 and max of durations, in ns / `scale` (µs by default)."""
    d = sorted(durations_ns)
    return {
        "p50": round(statistics.median(d) / scale, 2),
        "p99": round(d[min(len(d) - 1, int(0.99 * len(d)))] / scale, 2),
        "max": round(d[-1] / scale, 2),
    }


def _timed(calls: int, fn: Callable[[int], object]) -> list[int]:
    out = [0] * calls
    clock = time.perf_counter_ns
    for k in range(calls):
        start = clock()
        fn(k)
        out[k] = clock() - start
    return out


def run_core_bench(calls: int = 2000) -> dict[str, Any]:
    """Time the pure core; returns µs summaries per operation."""
    scenario = load_scenario(PAPER_CORRIDOR)
    amap = ActiveMap.from_scenario(scenario)
    plans = [(s.id, s.plan()) for s in scenario.signals]
    geometry = RoadGeometry.from_road(road_from_scenario(scenario))
    positions = [geometry.position_at(1500.0 * k / 997) for k in range(997)]

    def spat(k: int) -> None:
        sid, plan = plans[k % 4]
        amap.on_spat(spat_from_plan(sid, plan, 1000.0 + k))
        amap.signals()

    def tyre(k: int) -> None:
        lat, lon, _ = positions[k % len(positions)]
        amap.on_tyre(
            TyreSample(
                vehicle_id="b", timestamp=1000.0 + calls + k, lat=lat, lon=lon, mu=0.5, confidence=1
            )
        )

    return {
        "spat_us": _summary(_timed(calls, spat)),
        "tyre_us": _summary(_timed(calls, tyre)),
        "profile_us": _summary(_timed(calls, lambda _: amap.friction("corridor"))),
        "profile_cells": len(amap.friction("corridor").cells),
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _matching(publisher: zenoh.Publisher) -> bool:
    status: Any = publisher.matching_status
    return bool(status.matching)


def run_zenoh_bench(messages: int = 300) -> dict[str, Any]:
    """Time SPaT -> SignalState and get-map round trips over loopback; ms summaries."""
    scenario = load_scenario(PAPER_CORRIDOR)
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    client = zenoh.open(build_config(ZenohSettings(listen=[endpoint])))
    conf = build_config(ZenohSettings(connect=[endpoint]))
    conf.insert_json5("scouting/delay", "0")
    server = zenoh.open(conf)
    received: queue.Queue[float] = queue.Queue()
    key = keys.MAP_SIGNAL.key(site="demo", signal="TL1")
    sub = client.declare_subscriber(key, lambda _: received.put(time.perf_counter()))
    service = ActiveMapService(
        server, ActiveMap.from_scenario(scenario), MapStore(MEMORY), instance="bench"
    )
    runner = BackgroundService(service.run, "activemap-bench").start()
    try:
        service.ready.wait(5.0)
        spat_key = keys.SPAT_INGEST.key(site="demo", signal="TL1")
        publisher = client.declare_publisher(spat_key)
        deadline = time.monotonic() + 5.0
        # (the stubs type matching_status as bool; it is a MatchingStatus object)
        while not _matching(publisher) and time.monotonic() < deadline:
            time.sleep(0.01)
        plan = scenario.signals[0].plan()
        time.sleep(0.2)
        while not received.empty():
            received.get_nowait()
        latencies: list[int] = []
        for k in range(messages):
            sent = time.perf_counter()
            put_model(client, spat_key, spat_from_plan("TL1", plan, 1000.0 + 0.5 * k))
            latencies.append(int((received.get(timeout=5.0) - sent) * 1e9))
        gets = _timed(
            min(messages, 200), lambda _: list(client.get(keys.map_all("demo"), timeout=5.0))
        )
        return {
            "messages": messages,
            "spat_to_state_ms": _summary(latencies, 1e6),
            "get_map_ms": _summary(gets, 1e6),
        }
    finally:
        runner.stop()
        sub.undeclare()  # type: ignore[no-untyped-call]
        server.close()  # type: ignore[no-untyped-call]
        client.close()  # type: ignore[no-untyped-call]


@click.command()
@click.option("--calls", type=click.IntRange(min=1), default=2000, show_default=True)
@click.option("--messages", type=click.IntRange(min=1), default=300, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def activemap(calls: int, messages: int, as_json: bool) -> None:
    """Benchmark the active map: core operations and Zenoh round trips (paper road)."""
    result = {"core": run_core_bench(calls), "zenoh": run_zenoh_bench(messages)}
    if as_json:
        click.echo(json.dumps(result))
        return
    for part, numbers in result.items():
        for name, value in numbers.items():
            click.echo(f"{part}.{name}: {value}")


if __name__ == "__main__":
    activemap()
