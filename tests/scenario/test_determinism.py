"""A run is deterministic for a seed (sensor noise, link loss), and the seed matters."""

from pathlib import Path

from services.contract.scenario import NetworkSpec, Scenario
from simulator.metrics import NONDETERMINISTIC, summarize
from simulator.report import write_outputs
from simulator.runner import RunConfig, run_scenario
from simulator.sensors import SensorConfig


def _run(scenario: Scenario, seed: int, out: Path) -> dict[str, object]:
    config = RunConfig(seed=seed, sensors=SensorConfig(gps_noise_m=1.5, can_speed_noise_mps=0.05))
    result = run_scenario(scenario, ["mtla"], config)
    write_outputs(result, out)
    summary = summarize(result)["mtla"]
    for key in NONDETERMINISTIC:
        summary.pop(key)
        summary["vehicles"]["ego"].pop(key)
    return summary


def test_same_seed_same_run_other_seed_other_run(paper_scenario: Scenario, tmp_path: Path) -> None:
    lossy = paper_scenario.model_copy(update={"network": NetworkSpec(latency_ms=30.0, loss=0.05)})
    a = _run(lossy, 7, tmp_path / "a")
    b = _run(lossy, 7, tmp_path / "b")
    c = _run(lossy, 8, tmp_path / "c")
    assert a == b
    assert (tmp_path / "a" / "mtla.csv").read_bytes() == (tmp_path / "b" / "mtla.csv").read_bytes()
    assert (tmp_path / "a" / "mtla.csv").read_bytes() != (tmp_path / "c" / "mtla.csv").read_bytes()
    assert a["link"] != c["link"]
    link = a["link"]
    assert isinstance(link, dict) and link["uplink_lost"] > 0 and link["downlink_lost"] > 0
