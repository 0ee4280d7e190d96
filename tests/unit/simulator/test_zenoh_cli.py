"""`tla scenario run --via-zenoh` and `tla simulate` arguments (click runner, in this process):
the options are checked before anything runs, a lock-step run writes the in-process outputs
plus its Zenoh counters."""

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result

from scenarios import PAPER_CORRIDOR
from services.cli import cli

PAPER: dict[str, Any] = json.loads(PAPER_CORRIDOR.read_text())


def small(tmp_path: Path) -> Path:
    """The paper's road cut to its first light and 40 s."""
    data = copy.deepcopy(PAPER)
    data["road"]["length_m"] = 400.0
    data["signals"] = data["signals"][:1]
    data["friction"] = [{"from_m": 0.0, "to_m": 400.0, "mu": 0.9}]
    data["duration_s"] = 40.0
    path = tmp_path / "small.json"
    path.write_text(json.dumps(data))
    return path


def invoke(*args: str) -> Result:
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


@pytest.mark.zenoh
def test_a_lock_step_run_writes_the_outputs_with_its_zenoh_counters(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke(
        "scenario", "run", str(small(tmp_path)), "--via-zenoh", "--driver", "baseline,mtla",
        "--site", "cli", "--out", str(out),
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "via Zenoh (embedded (tcp/127.0.0.1:" in result.output and "0 missed" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["baseline"]["via_zenoh"] is False and "zenoh" not in summary["baseline"]
    z = summary["mtla"]["zenoh"]
    assert summary["mtla"]["via_zenoh"] is True
    assert z["site"] == "cli" and z["advisory_mode"] == "mtla" and z["misses"] == 0
    assert z["fixes"] == summary["mtla"]["advice"]["samples_at_edge"] > 0
    assert sorted(p.name for p in out.iterdir()) == [
        "baseline.csv",
        "mtla.csv",
        "report.html",
        "summary.json",
    ]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--site", "x"], "'--site': only with --via-zenoh"),
        (["--connect", "tcp/127.0.0.1:7447"], "'--connect': only with --via-zenoh"),
        (["--mode", "nmpc"], "'--mode': only with --via-zenoh"),
        (["--via-zenoh", "--site", "a/b"], "'--site'"),
        (
            ["--via-zenoh", "--connect", "tcp/127.0.0.1:7447", "--driver", "nmpc"],
            "needs an advisory in mode nmpc; the advisory runs in mode mtla",
        ),
        (
            ["--via-zenoh", "--mode", "nmpc", "--driver", "mtla"],
            "needs an advisory in mode mtla; the advisory runs in mode nmpc",
        ),
        (["--via-zenoh", "--deadline", "0"], "'--deadline'"),
        (["--via-zenoh", "--connect", "nonsense"], "endpoint"),
    ],
)
def test_bad_lock_step_arguments_are_refused_before_anything_runs(
    tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "out"
    result = invoke("scenario", "run", str(small(tmp_path)), "--out", str(out), *args)
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--speed", "0"], "'--speed'"),
        (["--driver", "robot"], "'--driver'"),
        (["--site", "a b"], "'--site'"),
        (["--dt", "2"], "'--dt'"),
        (["--scenario", "/nonexistent.json"], "'--scenario'"),
    ],
)
def test_bad_simulate_arguments_are_refused(args: list[str], message: str) -> None:
    result = invoke("simulate", *args)
    assert result.exit_code == 2, result.output
    assert message in result.output
