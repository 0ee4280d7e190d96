"""Speed of the HMI's state core: ingesting messages and building the pushed snapshots.

    python -m hmi.bench [--vehicles 1,10,50] [--history-s 300]

For each fleet size, the paper corridor's map is loaded and every vehicle gets `history_s`
seconds of 10 Hz advisories and GPS fixes (timed: decode with the contract codec + state
update, per message); then the operator snapshot (`SiteView` + JSON, what /ws/site sends at up
to 5 Hz per client) and one driver snapshot (`VehiclePage` + JSON) are timed. Prints JSON.
"""

import argparse
import json
import statistics
import sys
import time
from typing import Any

from hmi.sample_data import CorridorSample, ScriptedDrive
from hmi.state import SiteState
from scenarios import PAPER_CORRIDOR
from services.contract import Advisory, GpsSample, decode, encode
from services.contract.scenario import load_scenario


def _timed(fn: Any, repeat: int) -> tuple[float, float, int]:
    """(median ms, p95 ms, bytes of the last result) of `repeat` calls of `fn`."""
    times, size = [], 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
        size = len(out)
    times.sort()
    return statistics.median(times), times[int(0.95 * (len(times) - 1))], size


def run(vehicles: int, history_s: float) -> dict[str, Any]:
    """Bench one fleet size; returns timings in ms and snapshot sizes in bytes."""
    sample = CorridorSample(load_scenario(PAPER_CORRIDOR))
    drive = ScriptedDrive(length_m=sample.road.length_m)
    state = SiteState("demo", history_s=history_s)
    local0 = 1_700_000_000.0
    state.on_road(sample.road, local0)
    t_end = min(history_s, drive.duration_s)
    messages: list[tuple[str, bytes, str]] = []
    t = 0.0
    while t < t_end:
        for k in range(vehicles):
            st = drive.at(t)
            if st is None:
                continue
            vid = f"v{k}"
            adv = sample.advisory(vid, t, st.s_m, st.warning, v_ref_mps=st.v_ref_mps)
            messages.append(("advisory", *encode(adv)))
            messages.append(("gps", *encode(sample.gps(vid, t, st.s_m, st.v_mps))))
        t += 0.1
    signals_every = max(1, len(messages) // max(1, int(t_end)))
    t0 = time.perf_counter()
    for n, (kind, payload, enc) in enumerate(messages):
        now = local0 + n * 1e-4
        if kind == "advisory":
            state.on_advisory(decode(Advisory, payload, enc), now)
        else:
            state.on_gps(decode(GpsSample, payload, enc), now)
        if n % signals_every == 0:
            for sig in sample.signal_states(n / signals_every):
                state.on_signal(sig, now)
    ingest_us = (time.perf_counter() - t0) / max(1, len(messages)) * 1e6
    now = local0 + len(messages) * 1e-4
    site_med, site_p95, site_bytes = _timed(lambda: state.site_view(now).model_dump_json(), 30)
    page_med, page_p95, page_bytes = _timed(
        lambda: state.vehicle_page("v0", now).model_dump_json(), 200
    )
    return {
        "vehicles": vehicles,
        "messages": len(messages),
        "ingest_us_per_message": round(ingest_us, 1),
        "site_snapshot_ms": {"median": round(site_med, 2), "p95": round(site_p95, 2)},
        "site_snapshot_bytes": site_bytes,
        "vehicle_snapshot_ms": {"median": round(page_med, 3), "p95": round(page_p95, 3)},
        "vehicle_snapshot_bytes": page_bytes,
    }


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", default="1,10,50", help="fleet sizes, comma-separated")
    parser.add_argument("--history-s", type=float, default=300.0, help="history per vehicle, s")
    args = parser.parse_args()
    sizes = [int(x) for x in args.vehicles.split(",") if x.strip()]
    results = [run(n, args.history_s) for n in sizes]
    sys.stdout.write(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
