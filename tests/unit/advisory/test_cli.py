"""`tla advise` and `tla bench mtla` through the real `tla` command group."""

import json
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from services.cli import cli
from services.contract import Advisory


def test_advise_prints_one_advisory(paper_scenario_path: Path) -> None:
    args = ["advise", str(paper_scenario_path), "--t", "0", "--s", "0", "--v-kmh", "40", "--json"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    adv = Advisory.model_validate_json(result.output)
    assert adv.warning == "green" and adv.mode == "mtla" and adv.reason == "ok"
    assert adv.road_id == "corridor" and adv.vehicle_id == "ego" and adv.s_m == 0.0
    assert [t.signal_id for t in adv.targets] == ["TL1", "TL2"]


def test_advise_mu_override_changes_the_advice(paper_scenario_path: Path) -> None:
    # 30 m before TL1, red (t = 50 s), at 50 km/h: the stop deceleration is friction-capped.
    base = ["advise", str(paper_scenario_path), "--t", "50", "--s", "270", "--v-kmh", "50"]
    dry = Advisory.model_validate_json(CliRunner().invoke(cli, [*base, "--json"]).output)
    icy = Advisory.model_validate_json(
        CliRunner().invoke(cli, [*base, "--mu", "0.2", "--json"]).output
    )
    assert dry.reason == icy.reason == "no-feasible"
    assert icy.a_ref_mps2 is not None and dry.a_ref_mps2 is not None
    assert icy.a_ref_mps2 > dry.a_ref_mps2  # gentler: 0.5 * 0.2 * g
    assert abs(icy.a_ref_mps2) <= 0.5 * 0.2 * 9.81 + 1e-9


def test_advise_text_output_and_errors(paper_scenario_path: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    text = runner.invoke(cli, ["advise", str(paper_scenario_path), "--t=0", "--s=0", "--v-kmh=40"])
    assert text.exit_code == 0 and text.output.startswith("warning=green")
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x"}', encoding="utf-8")
    res = runner.invoke(cli, ["advise", str(bad), "--t=0", "--s=0", "--v-kmh=40"])
    assert res.exit_code != 0 and "not a valid scenario" in res.output
    res = runner.invoke(cli, ["advise", str(paper_scenario_path), "--t=0", "--s=0", "--v-kmh=-5"])
    assert res.exit_code != 0 and "--v-kmh" in res.output
    res = runner.invoke(cli, ["advise", str(paper_scenario_path), "--t=nan", "--s=0", "--v-kmh=5"])
    assert res.exit_code != 0 and "finite" in res.output


def test_bench_mtla_prints_the_numbers() -> None:
    result = CliRunner().invoke(cli, ["bench", "mtla", "--json", "--calls", "300"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert {"calls_per_s", "p50_us", "p99_us"} <= data.keys()
    assert data["calls"] == 300 and data["lights_ahead"] == 4
    assert data["calls_per_s"] > 0 and data["p99_us"] >= data["p50_us"] > 0
    assert sum(data["warnings"].values()) == 300


def test_advise_as_a_process(paper_scenario_path: Path) -> None:
    code = "from services.cli import main; main()"
    args = ["advise", str(paper_scenario_path), "--t", "10", "--s", "100", "--v-kmh", "45"]
    out = subprocess.run(
        [sys.executable, "-c", code, *args, "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    Advisory.model_validate_json(out.stdout)
