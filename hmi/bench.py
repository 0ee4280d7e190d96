"""Speed of the HMI's state core: ingesting messages and building the pushed snapshots.

    tla bench hmi [--vehicles 1,10,50] [--history-s 300] [--json]

For each fleet size, the paper corridor's map is loaded and every vehicle gets `history_s`
seconds of 10 Hz advisories and GPS fixes (timed: decode with the contract codec + state
update, per message); then the operator snapshot (`SiteView` + JSON, what /ws/site sends at up
to 5 Hz per client) and one driver snapshot (`VehiclePage` + JSON) are timed. Prints a line
per fleet size, or one JSON object with `--json`.
"""

import json
import statistics
import time
from typing import Any

import click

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


def _sizes(value: str) -> list[int]:
    try:
        sizes = [int(x) for x in value.split(",") if x.strip()]
    except ValueError as exc:
        raise click.BadParameter(f"not a comma-separated list of integers: {value!r}") from exc
    if not sizes or min(sizes) < 1:
        raise click.BadParameter(f"fleet sizes must be integers >= 1: {value!r}")
    return sizes


@click.command("hmi")
@click.option(
    "--vehicles", default="1,10,50", show_default=True, help="Fleet sizes, comma-separated."
)
@click.option(
    "--history-s",
    type=click.FloatRange(min=1.0),
    default=300.0,
    show_default=True,
    help="History per vehicle, s.",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def hmi(vehicles: str, history_s: float, as_json: bool) -> None:
    """Benchmark the HMI's state core: ingest per message, operator and driver snapshots."""
    try:
        sizes = _sizes(vehicles)
    except click.BadParameter as exc:
        exc.param_hint = "'--vehicles'"
        raise
    results = [run(n, history_s) for n in sizes]
    if as_json:
        click.echo(json.dumps({"history_s": history_s, "fleets": results}))
        return
    for r in results:
        click.echo(
            f"hmi: {r['vehicles']} vehicle(s), {r['messages']} messages: ingest "
            f"{r['ingest_us_per_message']} us/message; operator snapshot "
            f"{r['site_snapshot_ms']['median']} ms (p95 {r['site_snapshot_ms']['p95']}), "
            f"{r['site_snapshot_bytes']} B; driver snapshot "
            f"{r['vehicle_snapshot_ms']['median']} ms, {r['vehicle_snapshot_bytes']} B"
        )


if __name__ == "__main__":
    hmi()
