"""Benchmarks of the simulator (numbers printed, never asserted).

- `tla bench scenario`: wall time of the paper's road per driver (steps/s, the edge half's
  compute time per sample);
- `tla bench sweep`: the random-corridor properties over many seeds (`simulator.corridors`),
  optionally with GPS noise, a slower or lossier link: violations of the advised driver's
  properties, stops and energy of both drivers, guard interventions.
"""

import json
import statistics
import time
from typing import Any

import click
import numpy as np

from scenarios import PAPER_CORRIDOR
from services.contract.scenario import NetworkSpec, load_scenario
from simulator.corridors import random_corridor
from simulator.metrics import reduction_pct, summarize
from simulator.runner import RunConfig, run_scenario
from simulator.sensors import SensorConfig


def run_paper_bench(
    repeat: int = 3, drivers: tuple[str, ...] = ("baseline", "mtla")
) -> dict[str, Any]:
    """Time `repeat` runs of the paper's road per driver."""
    scenario = load_scenario(PAPER_CORRIDOR)
    out: dict[str, Any] = {"repeat": repeat}
    for name in drivers:
        walls, steps, compute = [], 0, []
        for _ in range(repeat):
            t0 = time.perf_counter()
            result = run_scenario(scenario, [name], RunConfig())
            walls.append(time.perf_counter() - t0)
            run = result.runs[name][0]
            steps = len(run.columns["t_s"]) - 1
            compute = run.compute_ms
        best = min(walls)
        out[name] = {
            "steps": steps,
            "wall_s_best": round(best, 4),
            "wall_s_median": round(statistics.median(walls), 4),
            "steps_per_s": round(steps / best, 1),
            "edge_ms_p50": round(float(np.percentile(compute, 50)), 4) if compute else None,
            "edge_ms_p99": round(float(np.percentile(compute, 99)), 4) if compute else None,
        }
    return out


def run_sweep(
    seeds: range,
    gps_noise_m: float = 0.0,
    latency_ms: float | None = None,
    loss: float | None = None,
) -> dict[str, Any]:
    """Baseline and MTLA over the random corridors `seeds`; property violations listed."""
    violations: list[dict[str, Any]] = []
    stops = {"baseline": 0, "mtla": 0}
    guards = 0
    reductions: list[float] = []
    t0 = time.perf_counter()
    for seed in seeds:
        scenario = random_corridor(seed)
        if latency_ms is not None or loss is not None:
            net = scenario.network
            scenario = scenario.model_copy(
                update={
                    "network": NetworkSpec(
                        latency_ms=net.latency_ms if latency_ms is None else latency_ms,
                        loss=net.loss if loss is None else loss,
                    )
                }
            )
        config = RunConfig(seed=seed, sensors=SensorConfig(gps_noise_m=gps_noise_m))
        summary = summarize(run_scenario(scenario, ["baseline", "mtla"], config))
        base, mtla = summary["baseline"], summary["mtla"]
        stops["baseline"] += base["stops"]
        stops["mtla"] += mtla["stops"]
        guards += mtla["guard_interventions"]
        red = reduction_pct(base["energy_kwh_per_100km"], mtla["energy_kwh_per_100km"])
        if red is not None:
            reductions.append(red)
        problems = []
        if mtla["red_crossings"] or mtla["yellow_crossings"]:
            problems.append("crossed on red/yellow")
        if mtla["speeding_s"] > 0.0:
            problems.append("speeding")
        if mtla["friction_limited_steps"] or mtla["max_friction_use"] > 1.0:
            problems.append("needed more than mu*g")
        if not mtla["reached_end"]:
            problems.append("did not reach the end")
        if mtla["stops"] > base["stops"]:
            problems.append("more stops than the baseline")
        if problems:
            violations.append({"seed": seed, "problems": problems})
    return {
        "corridors": len(seeds),
        "wall_s": round(time.perf_counter() - t0, 2),
        "violations": violations,
        "stops": stops,
        "guard_interventions": guards,
        "energy_reduction_pct_median": round(float(np.median(reductions)), 2)
        if reductions
        else None,
        "gps_noise_m": gps_noise_m,
        "latency_ms": latency_ms,
        "loss": loss,
    }


@click.command("scenario")
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def scenario(repeat: int, as_json: bool) -> None:
    """Wall time of the paper's road per driver (best of --repeat)."""
    result = run_paper_bench(repeat)
    if as_json:
        click.echo(json.dumps(result))
        return
    for name in ("baseline", "mtla"):
        r = result[name]
        click.echo(
            f"{name}: {r['steps']} steps in {r['wall_s_best']} s ({r['steps_per_s']:.0f} steps/s)"
            + (
                f", edge p50 {r['edge_ms_p50']} ms, p99 {r['edge_ms_p99']} ms"
                if r["edge_ms_p50"]
                else ""
            )
        )


@click.command("sweep")
@click.option("--seeds", default="0:200", show_default=True, help="A:B, the seeds A..B-1.")
@click.option("--gps-noise", "gps_noise_m", type=click.FloatRange(min=0.0), default=0.0)
@click.option("--latency-ms", type=click.FloatRange(min=0.0), default=None)
@click.option("--loss", type=click.FloatRange(min=0.0, max=1.0, max_open=True), default=None)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def sweep(
    seeds: str, gps_noise_m: float, latency_ms: float | None, loss: float | None, as_json: bool
) -> None:
    """The random-corridor properties of the advised driver over many seeds."""
    try:
        a, b = (int(x) for x in seeds.split(":"))
    except ValueError as exc:
        raise click.BadParameter("use A:B with integers", param_hint="'--seeds'") from exc
    if b <= a:
        raise click.BadParameter("B must be greater than A", param_hint="'--seeds'")
    result = run_sweep(range(a, b), gps_noise_m, latency_ms, loss)
    if as_json:
        click.echo(json.dumps(result))
        return
    click.echo(
        f"{result['corridors']} corridors in {result['wall_s']} s: "
        f"{len(result['violations'])} with violations, stops baseline {result['stops']['baseline']}"
        f" / mtla {result['stops']['mtla']}, guard interventions {result['guard_interventions']},"
        f" median energy reduction {result['energy_reduction_pct_median']} %"
    )
    for v in result["violations"]:
        click.echo(f"  seed {v['seed']}: {', '.join(v['problems'])}")
