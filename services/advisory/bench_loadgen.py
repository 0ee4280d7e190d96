"""Load generator of `tla bench e2e`: vehicles publishing (`publish`) and a receiver of their
advisories (`receive`), each run in its own process:

    python -m services.advisory.bench_loadgen publish --connect EP --vehicles N --prefix P
        --warmup S --duration S [--site S] [--rate-hz 10]
    python -m services.advisory.bench_loadgen receive --connect EP [--site S]

Each prints `ready` once its session and declarations are up, then reads one line on stdin:
the wall-clock time to start publishing at (`publish`) or to stop receiving at (`receive`).

`publish`: N vehicles drive the paper road at 11 m/s from starts spread over its first
1200 m (looping back to 0 at 1350 m); each publishes a CAN sample then a GPS fix at `rate_hz`,
the N instants spread evenly over the period (real vehicles are not synchronised), from the
wall-clock start time. A fix's `timestamp` is the wall-clock time just before its put.
Fixes due in the window [start_at + warmup, + duration) are *counted*; publishing stops at the
window's end. Prints one JSON object: the counted timestamps per vehicle and the publishing lag.

`receive`: takes every advisory of the site until the wall-clock stop time and prints, per
vehicle, each advisory's `sample_timestamp` and its latency = wall-clock time at receipt minus
`sample_timestamp` (the GPS put), s. Publisher and receiver read the same system clock; the
receiver is a separate process so that neither waits for the other's GIL.

Payloads are formatted by hand (no pydantic) and positions are interpolated linearly in a table
computed once with `RoadGeometry.position_at` every metre (the road's own geometry, to well
under a millimetre over a metre), so that the generator spends its time on Zenoh.
"""

import argparse
import json
import sys
import threading
import time
from collections import defaultdict
from typing import Any

import zenoh

from scenarios import PAPER_CORRIDOR
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import keys
from services.contract.scenario import load_scenario
from services.geometry import RoadGeometry, road_from_scenario

SPEED_MPS = 11.0
TABLE_STEP_M = 1.0
START_SPAN_M = 1200.0
LOOP_AT_M = 1350.0
JSON = "application/json"
STAMP_FIELD = b'"sample_timestamp":'


def position_table(step_m: float = TABLE_STEP_M) -> list[tuple[float, float, float]]:
    """(lat, lon, heading) of the paper road every `step_m` metres up to `LOOP_AT_M`."""
    geometry = RoadGeometry.from_road(road_from_scenario(load_scenario(PAPER_CORRIDOR)))
    n = int(LOOP_AT_M / step_m) + 1
    return [geometry.position_at(k * step_m) for k in range(n)]


def _session(args: argparse.Namespace) -> zenoh.Session:
    return zenoh.open(build_config(ZenohSettings(connect=args.connect, mode="client")))


def _ready_then_time() -> float:
    """Say `ready` on stdout, then read the wall-clock time (s) the caller sends on stdin."""
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    wall_time = float(sys.stdin.readline())
    left = wall_time - time.time()
    if left > 0:
        time.sleep(left)
    return wall_time


def publish(args: argparse.Namespace) -> dict[str, Any]:
    """Drive the fleet (see the module docstring); returns the counted fixes and the lag."""
    table = position_table()
    n = args.vehicles
    ids = [f"{args.prefix}{k}" for k in range(n)]
    start_s = [START_SPAN_M * k / n for k in range(n)]
    counted: list[list[float]] = [[] for _ in range(n)]
    with _session(args) as session:
        gps = [
            session.declare_publisher(keys.VEHICLE_GPS.key(site=args.site, vehicle=v)) for v in ids
        ]
        can = [
            session.declare_publisher(keys.VEHICLE_CAN.key(site=args.site, vehicle=v)) for v in ids
        ]
        start_at = _ready_then_time()
        cpu_start = time.process_time()
        # Vehicle k publishes at t0 + (j + k / n) * period, j = 0, 1, ... (perf_counter clock).
        t0 = time.perf_counter() - (time.time() - start_at)
        period = 1.0 / args.rate_hz
        window = (t0 + args.warmup, t0 + args.warmup + args.duration)
        lag_max = lag_sum = 0.0
        puts = slot = 0
        while True:
            j, k = divmod(slot, n)
            due = t0 + (j + k / n) * period
            if due >= window[1]:
                break
            now = time.perf_counter()
            if due > now:
                time.sleep(due - now)
                now = time.perf_counter()
            lag = now - due
            lag_sum += lag
            lag_max = max(lag_max, lag)
            s = (start_s[k] + SPEED_MPS * (now - t0)) % LOOP_AT_M
            i = min(int(s / TABLE_STEP_M), len(table) - 2)
            u = s / TABLE_STEP_M - i
            (lat0, lon0, heading), (lat1, lon1, _) = table[i], table[i + 1]
            lat, lon = lat0 + u * (lat1 - lat0), lon0 + u * (lon1 - lon0)
            vid = ids[k]
            stamp = time.time()
            can[k].put(
                f'{{"vehicle_id":"{vid}","timestamp":{stamp!r},"speed_mps":{SPEED_MPS},'
                f'"accel_mps2":0.0}}',
                encoding=JSON,
            )
            gps[k].put(
                f'{{"vehicle_id":"{vid}","timestamp":{stamp!r},"lat":{lat!r},"lon":{lon!r},'
                f'"heading_deg":{heading!r},"speed_mps":{SPEED_MPS}}}',
                encoding=JSON,
            )
            if window[0] <= due:
                counted[k].append(stamp)
            puts += 1
            slot += 1
        cpu = time.process_time() - cpu_start
    return {
        "vehicles": n,
        "rate_hz": args.rate_hz,
        "nominal": n * args.duration * args.rate_hz,
        "counted": dict(zip(ids, counted, strict=True)),
        "puts": puts,
        "cpu_s": round(cpu, 3),
        "publish_lag_ms": {
            "mean": round(lag_sum / max(puts, 1) * 1e3, 3),
            "max": round(lag_max * 1e3, 3),
        },
    }


def receive(args: argparse.Namespace) -> dict[str, Any]:
    """Collect advisories until `stop_at` (see the module docstring)."""
    answered: dict[str, dict[float, float]] = defaultdict(dict)
    lock = threading.Lock()
    cpu_start = time.process_time()
    with _session(args) as session:
        subscriber = session.declare_subscriber(
            keys.VEHICLE_ADVISORY.wildcard(site=args.site), zenoh.handlers.FifoChannel(65_536)
        )
        channel = subscriber.handler

        def drain() -> None:
            try:
                while True:
                    sample: zenoh.Sample | None = channel.recv()
                    while sample is not None:
                        received = time.time()
                        payload = sample.payload.to_bytes()
                        at = payload.find(STAMP_FIELD)
                        if at >= 0:
                            start = at + len(STAMP_FIELD)
                            stamp = float(payload[start : payload.find(b",", start)])
                            vehicle = str(sample.key_expr).split("/")[3]
                            with lock:
                                answered[vehicle][stamp] = received - stamp
                        sample = channel.try_recv()
            except zenoh.ZError:  # the channel is closed: the session is closing
                return

        threading.Thread(target=drain, name="receive", daemon=True).start()
        _ready_then_time()
        with lock:
            result = {v: list(by_stamp.items()) for v, by_stamp in answered.items()}
    return {"answered": result, "cpu_s": round(time.process_time() - cpu_start, 3)}


def main() -> None:
    """Parse the arguments, run the role, print its JSON result."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    roles = parser.add_subparsers(dest="role", required=True)
    pub = roles.add_parser("publish")
    rec = roles.add_parser("receive")
    for p in (pub, rec):
        p.add_argument("--connect", action="append", required=True)
        p.add_argument("--site", default="bench")
    pub.add_argument("--vehicles", type=int, required=True)
    pub.add_argument("--prefix", default="b")
    pub.add_argument("--warmup", type=float, default=1.0)
    pub.add_argument("--duration", type=float, default=5.0)
    pub.add_argument("--rate-hz", type=float, default=10.0)
    args = parser.parse_args()
    if args.role == "publish" and args.vehicles < 1:
        parser.error("--vehicles must be >= 1")
    result = publish(args) if args.role == "publish" else receive(args)
    sys.stdout.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
