"""Random corridors (`simulator.corridors`, seeded: 2-6 lights, cycles 60-120 s with
green/yellow/red plans, limits 30-70 km/h, patches down to μ 0.3, varied entry times and speeds):
the MTLA-advised driver never crosses on red or yellow, never exceeds the limit, never needs
more than μ·g, reaches the end, and never stops more often than the baseline. A bigger sweep
belongs under bench/."""

import pytest

from services.contract.scenario import NetworkSpec
from simulator.corridors import random_corridor
from simulator.metrics import summarize
from simulator.runner import RunConfig, run_scenario
from simulator.sensors import SensorConfig

SEEDS = range(1000, 1024)


@pytest.mark.parametrize("seed", SEEDS)
def test_advised_driver_is_safe_and_never_worse(seed: int) -> None:
    scenario = random_corridor(seed)
    summary = summarize(run_scenario(scenario, ["baseline", "mtla"], RunConfig(seed=seed)))
    base, mtla = summary["baseline"], summary["mtla"]
    assert mtla["red_crossings"] == 0, mtla["crossings"]
    assert mtla["yellow_crossings"] == 0, mtla["crossings"]
    assert mtla["speeding_s"] == 0.0
    assert mtla["max_speed_kmh"] <= scenario.road.speed_limit_kmh + 1e-6
    assert mtla["friction_limited_steps"] == 0
    assert mtla["max_friction_use"] <= 1.0
    assert mtla["reached_end"]
    assert mtla["stops"] <= base["stops"], (mtla["stop_signals"], base["stop_signals"])
    # The baseline is the reference: it must be sane too.
    assert base["red_crossings"] == 0 and base["yellow_crossings"] == 0
    assert base["reached_end"]


def test_generator_covers_the_ranges() -> None:
    scenarios = [random_corridor(seed) for seed in SEEDS]
    n_lights = [len(s.signals) for s in scenarios]
    assert min(n_lights) >= 2 and max(n_lights) <= 6 and len(set(n_lights)) >= 4
    cycles = [sig.cycle_s for s in scenarios for sig in s.signals]
    assert min(cycles) >= 60 and max(cycles) <= 120
    states = {p.state for s in scenarios for sig in s.signals for p in sig.phases}
    assert states == {"green", "yellow", "red"}
    limits = {s.road.speed_limit_kmh for s in scenarios}
    assert min(limits) >= 30 and max(limits) <= 70 and len(limits) >= 4
    mus = [span.mu for s in scenarios for span in s.friction]
    assert min(mus) >= 0.3 and min(mus) < 0.5
    assert len({s.vehicles[0].start_time_s for s in scenarios}) == len(scenarios)
    assert random_corridor(1003) == random_corridor(1003)


@pytest.mark.parametrize("seed", [31, 39, 1100, 1101, 1102])
def test_no_red_crossing_with_gps_noise_and_a_poor_link(seed: int) -> None:
    """σ 3 m GPS noise, 100 ms latency, 10 % loss: the advice may be wrong (the stop-line guard
    then takes over and counts it), but the advised driver still never crosses on red."""
    scenario = random_corridor(seed)
    scenario = scenario.model_copy(update={"network": NetworkSpec(latency_ms=100.0, loss=0.1)})
    config = RunConfig(seed=seed, sensors=SensorConfig(gps_noise_m=3.0))
    mtla = summarize(run_scenario(scenario, ["mtla"], config))["mtla"]
    assert mtla["red_crossings"] == 0 and mtla["yellow_crossings"] == 0, mtla["crossings"]
    assert mtla["speeding_s"] == 0.0
    assert mtla["reached_end"]
    assert mtla["link"]["uplink_lost"] > 0
