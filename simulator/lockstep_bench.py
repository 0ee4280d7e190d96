"""`tla bench lockstep`: the paper's road in lock-step through the services (numbers printed,
never asserted): steps per second, the per-step round trip (fixes published -> advisories
received) and the equivalence with the in-process run (stops, energy, travel time).

    tla bench lockstep [--driver mtla|nmpc] [--repeat N] [--json] [--connect EP --site S]

Embedded services by default (one process, one Zenoh session: no network in the loop); with
`--connect` the services already running there (e.g. `tla activemap` and `tla advisory`
processes), whose round trip includes loopback TCP and the other processes.
"""

import json
import statistics
from typing import Any

import click

from scenarios import PAPER_CORRIDOR
from services.common.cli_options import site_option
from services.common.zenoh_setup import ZenohSettings, zenoh_options
from services.contract.scenario import load_scenario
from simulator.lockstep import LockstepError, ZenohRunOptions, run_via_zenoh, zenoh_summary
from simulator.metrics import summarize
from simulator.runner import run_scenario


def run_lockstep_bench(
    driver: str = "mtla", repeat: int = 3, options: ZenohRunOptions | None = None
) -> dict[str, Any]:
    """`repeat` lock-step runs of the paper's road with `driver`, and one in process."""
    scenario = load_scenario(PAPER_CORRIDOR)
    ref = summarize(run_scenario(scenario, [driver]))[driver]
    runs = []
    for _ in range(repeat):
        zrun = run_via_zenoh(scenario, [driver], options=options)
        via = summarize(zrun.result)[driver]
        z = zenoh_summary(zrun)[driver]["zenoh"]
        runs.append((via, z))
    via, z = runs[-1]
    e_via, e_ref = via["energy_kwh_per_100km"], ref["energy_kwh_per_100km"]
    return {
        "driver": driver,
        "services": z["services"],
        "repeat": repeat,
        "steps": z["steps"],
        "steps_per_s_median": round(statistics.median(r[1]["steps_per_s"] for r in runs), 1),
        "round_trip_ms_p50": round(
            statistics.median(r[1]["round_trip_ms"]["p50"] for r in runs), 3
        ),
        "round_trip_ms_p99": round(
            statistics.median(r[1]["round_trip_ms"]["p99"] for r in runs), 3
        ),
        "misses": sum(r[1]["misses"] for r in runs),
        "in_process": {
            "stops": ref["stops"],
            "energy_kwh_per_100km": e_ref,
            "travel_time_s": ref["travel_time_s"],
        },
        "via_zenoh": {
            "stops": via["stops"],
            "energy_kwh_per_100km": e_via,
            "travel_time_s": via["travel_time_s"],
        },
        "energy_rel_diff": abs(e_via - e_ref) / e_ref,
    }


@click.command()
@click.option("--driver", type=click.Choice(["mtla", "nmpc"]), default="mtla", show_default=True)
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True)
@site_option()
@click.option("--json", "as_json", is_flag=True, help="One JSON object on stdout.")
@zenoh_options(mode_alias=False)
def lockstep(
    *, driver: str, repeat: int, site: str, as_json: bool, zenoh_settings: ZenohSettings
) -> None:
    """The paper's road in lock-step through the services: speed and equivalence."""
    connected = bool(zenoh_settings.connect) or zenoh_settings.zenoh_config is not None
    options = ZenohRunOptions(
        site=site,
        mode=driver if connected else None,
        connect=zenoh_settings if connected else None,
    )
    try:
        out = run_lockstep_bench(driver, repeat, options)
    except LockstepError as exc:
        raise click.ClickException(str(exc)) from exc
    if as_json:
        click.echo(json.dumps(out))
        return
    ip, vz = out["in_process"], out["via_zenoh"]
    click.echo(
        f"{driver} lock-step, {out['services']}: {out['steps']} steps, "
        f"{out['steps_per_s_median']:.0f} steps/s (median of {repeat}), round trip p50 "
        f"{out['round_trip_ms_p50']:.3f} ms, p99 {out['round_trip_ms_p99']:.3f} ms, "
        f"{out['misses']} missed"
    )
    click.echo(
        f"  in process: {ip['stops']} stops, {ip['energy_kwh_per_100km']:.6f} kWh/100 km, "
        f"{ip['travel_time_s']:.3f} s; via Zenoh: {vz['stops']} stops, "
        f"{vz['energy_kwh_per_100km']:.6f} kWh/100 km, {vz['travel_time_s']:.3f} s "
        f"(energy differs by {100 * out['energy_rel_diff']:.2e} %)"
    )
