"""`tla bench mtla`: speed of one non-optimal MTLA decision with four lights ahead.

The states are a fixed pseudo-random mix on the paper's road (`scenarios/paper-corridor-4tl.json`):
abscissa before the first light (so four lights are ahead), speed 0-50 km/h, time over one
cycle, half of the calls with the previous result (hysteresis path). Each call is timed on its
own with `time.perf_counter_ns`; `calls_per_s` is calls over their summed time (so one slow call,
e.g. the process being descheduled on a shared core, counts in full; `p50_us` does not see it).
"""

import json
import random
import statistics
import time
from typing import Any

import click

from scenarios import PAPER_CORRIDOR
from services.advisory.mtla import Corridor, MtlaResult, advise_mtla
from services.common.signal_timing import signal_state_from_plan
from services.contract.scenario import KMH, load_scenario
from services.geometry import road_from_scenario


def paper_corridor(t_s: float = 0.0) -> Corridor:
    """The paper's road with its fixed-time signal states taken at time t_s (s)."""
    scenario = load_scenario(PAPER_CORRIDOR)
    road = road_from_scenario(scenario)
    states = [
        signal_state_from_plan(sig.id, road.road_id, sig.s_m, sig.plan(), t_s)
        for sig in scenario.signals
    ]
    return Corridor.from_map(road, states)


def run_mtla_bench(calls: int = 50_000, seed: int = 1) -> dict[str, Any]:
    """Time `calls` decisions; returns calls_per_s, p50_us, p99_us and the warning mix."""
    if calls < 1:
        raise ValueError(f"calls must be >= 1, got {calls}")
    corridor = paper_corridor(0.0)
    first_s = corridor.light_s[0]
    rnd = random.Random(seed)
    states = [
        (rnd.uniform(0.0, first_s - 1.0), rnd.uniform(0.0, 50.0) * KMH, rnd.uniform(0.0, 75.0))
        for _ in range(min(calls, 4096))
    ]
    previous: list[MtlaResult | None] = [
        advise_mtla(corridor, s, v, t) if k % 2 else None for k, (s, v, t) in enumerate(states)
    ]
    durations = [0] * calls
    warnings = {"green": 0, "red": 0, "none": 0}
    clock = time.perf_counter_ns
    n_states = len(states)
    for k in range(calls):
        s, v, t = states[k % n_states]
        prev = previous[k % n_states]
        start = clock()
        result = advise_mtla(corridor, s, v, t, previous=prev)
        durations[k] = clock() - start
        warnings[result.warning] += 1
    durations.sort()
    total_s = sum(durations) / 1e9
    return {
        "calls": calls,
        "calls_per_s": round(calls / total_s, 1) if total_s > 0 else None,
        "p50_us": round(statistics.median(durations) / 1e3, 2),
        "p99_us": round(durations[min(calls - 1, int(0.99 * calls))] / 1e3, 2),
        "mean_us": round(total_s * 1e6 / calls, 2),
        "max_us": round(durations[-1] / 1e3, 1),
        "lights_ahead": len(corridor.lights),
        "warnings": warnings,
    }


@click.command()
@click.option("--calls", type=click.IntRange(min=1), default=50_000, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def mtla(calls: int, as_json: bool) -> None:
    """Benchmark one non-optimal MTLA decision (four lights ahead, paper road)."""
    result = run_mtla_bench(calls)
    if as_json:
        click.echo(json.dumps(result))
    else:
        click.echo(
            f"mtla: {result['calls_per_s']:.0f} calls/s, p50 {result['p50_us']} us, "
            f"p99 {result['p99_us']} us over {calls} calls"
        )
