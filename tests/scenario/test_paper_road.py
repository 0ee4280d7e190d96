"""The paper's road (`paper-corridor-4tl.json`): driver 1 stops at the second, third and fourth
light; driver 2 with the non-optimal MTLA stops nowhere, crosses no red, never speeds and uses
less energy. Also: every summary field of SCENARIOS.md, the CSVs and the report."""

import csv
import json
import re
from pathlib import Path
from typing import Any

import pytest

from services.contract.scenario import Scenario
from simulator.metrics import summarize
from simulator.report import FIGURES, write_outputs
from simulator.runner import COLUMNS, RunConfig, ScenarioRun, run_scenario

SUMMARY_FIELDS = (
    "travel_time_s",
    "stops",
    "energy_kwh_per_100km",
    "aec_kwh_per_100km",
    "red_crossings",
    "yellow_crossings",
    "max_speed_kmh",
    "speeding_s",
    "max_abs_accel_mps2",
    "rms_jerk_mps3",
    "max_abs_jerk_mps3",
    "warnings",
    "advisory_compute_ms",
)


@pytest.fixture(scope="module")
def paper_run(paper_scenario: Scenario) -> ScenarioRun:
    return run_scenario(paper_scenario, ["baseline", "mtla"], RunConfig(seed=0))


@pytest.fixture(scope="module")
def summary(paper_run: ScenarioRun) -> dict[str, dict[str, Any]]:
    return summarize(paper_run)


def test_baseline_stops_at_lights_two_three_and_four(summary: dict[str, dict[str, Any]]) -> None:
    base = summary["baseline"]
    assert base["stops"] == 3
    assert base["stop_signals"] == ["TL2", "TL3", "TL4"]
    assert base["red_crossings"] == 0 and base["yellow_crossings"] == 0
    assert base["reached_end"] and base["travel_time_s"] is not None
    assert base["speeding_s"] == 0.0
    assert base["max_speed_kmh"] == pytest.approx(40.0)
    assert base["max_abs_accel_mps2"] <= 2.5 + 1e-9  # comfortable stops and drive-offs


def test_mtla_takes_the_green_wave(summary: dict[str, dict[str, Any]]) -> None:
    base, mtla = summary["baseline"], summary["mtla"]
    assert mtla["stops"] == 0
    assert mtla["red_crossings"] == 0 and mtla["yellow_crossings"] == 0
    assert mtla["speeding_s"] == 0.0 and mtla["max_speed_kmh"] <= 50.0 + 1e-6
    assert mtla["guard_interventions"] == 0
    assert mtla["reached_end"]
    assert [c["colour"] for c in mtla["crossings"]] == ["green"] * 4
    assert mtla["energy_kwh_per_100km"] < base["energy_kwh_per_100km"]
    assert mtla["aec_kwh_per_100km"] < base["aec_kwh_per_100km"]
    assert mtla["travel_time_s"] < base["travel_time_s"]
    assert mtla["warnings"]["green"] >= 1  # the paper's first advice: speed up
    assert mtla["advisory_compute_ms"]["p50"] is not None


def test_summary_has_every_field(summary: dict[str, dict[str, Any]]) -> None:
    assert list(summary) == ["baseline", "mtla"]
    for obj in summary.values():
        for name in SUMMARY_FIELDS:
            assert name in obj, name
        assert set(obj["warnings"]) == {"green", "red"}
        assert set(obj["advisory_compute_ms"]) == {"p50", "p99", "max"}
        assert set(obj["vehicles"]) == {"ego"}
    assert summary["baseline"]["advisory_compute_ms"] == {"p50": None, "p99": None, "max": None}


def test_outputs_on_disk(paper_run: ScenarioRun, tmp_path: Path) -> None:
    written = write_outputs(paper_run, tmp_path)
    assert sorted(p.name for p in written) == [
        "baseline.csv",
        "mtla.csv",
        "report.html",
        "summary.json",
    ]
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["mtla"]["stops"] == 0 and on_disk["baseline"]["stops"] == 3
    with (tmp_path / "mtla.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == COLUMNS
    first = dict(zip(COLUMNS, rows[1], strict=True))
    assert float(first["t_s"]) == 0.0 and float(first["s_m"]) == 0.0
    assert float(first["v_mps"]) == pytest.approx(40 / 3.6)
    last = dict(zip(COLUMNS, rows[-1], strict=True))
    assert float(last["s_m"]) >= 1500.0
    assert float(last["energy_kwh"]) == pytest.approx(on_disk["mtla"]["energy_kwh"])
    html = (tmp_path / "report.html").read_text()
    for fid, _title in FIGURES:
        pattern = rf'<figure id="fig-{fid}"><img alt="[^"]+" src="data:image/png;base64,([^"]+)"'
        match = re.search(pattern, html)
        assert match is not None, fid
        assert len(match.group(1)) > 5000  # a real picture, not an empty one
    assert "http://" not in html and "https://" not in html  # self-contained


@pytest.mark.parametrize("dt_s", [0.05, 0.2])
def test_outcome_does_not_hinge_on_the_step(
    paper_scenario: Scenario, summary: dict[str, dict[str, Any]], dt_s: float
) -> None:
    other = summarize(run_scenario(paper_scenario, ["baseline", "mtla"], RunConfig(dt_s=dt_s)))
    for name in ("baseline", "mtla"):
        assert other[name]["stop_signals"] == summary[name]["stop_signals"]
        assert other[name]["red_crossings"] == 0
        assert other[name]["energy_kwh_per_100km"] == pytest.approx(
            summary[name]["energy_kwh_per_100km"], rel=5e-3
        )
        assert other[name]["travel_time_s"] == pytest.approx(
            summary[name]["travel_time_s"], abs=0.5
        )
