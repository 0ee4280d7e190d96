"""`tla scenario run`: every invalid file or argument is refused with a clear message and a
non-zero exit before anything runs (no output directory appears); a good run writes the files
of SCENARIOS.md; the console script works end to end."""

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from scenarios import PAPER_CORRIDOR
from services.cli import cli
from simulator.drivers import DRIVERS

PAPER: dict[str, Any] = json.loads(PAPER_CORRIDOR.read_text())


def small() -> dict[str, Any]:
    """The paper's road cut to its first light and 60 s: runs in a fraction of a second."""
    data = copy.deepcopy(PAPER)
    data["road"]["length_m"] = 400.0
    data["signals"] = data["signals"][:1]
    data["friction"] = [{"from_m": 0.0, "to_m": 400.0, "mu": 0.9}]
    data["duration_s"] = 60.0
    return data


def invoke(args: list[str]) -> Any:
    return CliRunner().invoke(cli, ["scenario", "run", *args], catch_exceptions=False)


def write(tmp_path: Path, data: dict[str, Any] | str) -> Path:
    path = tmp_path / "scenario.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def _set(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


BAD_FILES = [
    (("road",), KeyError, "road: Field required"),
    (("duration_s",), KeyError, "duration_s: Field required"),
    (("road", "length_m"), -5.0, "road.length_m"),
    (("signals", 0, "s_m"), 2000.0, "signals[0].s_m"),
    (("signals", 0, "s_m"), -3.0, "signals[0].s_m"),
    (("signals", 0, "phases", 0, "duration_s"), 10.0, "phases sum to 45 s but cycle_s is 75 s"),
    (("signals", 0, "phases", 0, "state"), "blue", "signals[0].phases[0].state"),
    (("friction", 0, "mu"), 2.0, "friction[0].mu"),
    (("friction", 0, "mu"), -0.1, "friction[0].mu"),
    (("friction", 0, "to_m"), 2000.0, "friction[0].to_m"),
    (("vehicles", 0, "v0_kmh"), -1.0, "vehicles[0].v0_kmh"),
    (("vehicles", 0, "start_time_s"), 500.0, "vehicles[0].start_time_s"),
    (("network", "loss"), 1.5, "network.loss"),
    (("vehicles",), [], "vehicles"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD_FILES)
def test_bad_file_is_refused_before_anything_runs(
    tmp_path: Path, path: tuple[Any, ...], value: Any, message: str
) -> None:
    scen = write(tmp_path, _set(small(), path, value))
    out = tmp_path / "out"
    result = invoke([str(scen), "--driver", "baseline", "--out", str(out)])
    assert result.exit_code == 1
    assert message in result.output
    assert not out.exists()


@pytest.mark.parametrize(
    ("content", "message"),
    [("{not json", "is not JSON: line 1"), ("[1, 2]", "is not a valid scenario")],
)
def test_unreadable_file(tmp_path: Path, content: str, message: str) -> None:
    result = invoke([str(write(tmp_path, content)), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1 and message in result.output
    assert not (tmp_path / "out").exists()


def test_missing_file(tmp_path: Path) -> None:
    result = invoke([str(tmp_path / "nope.json"), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1 and "cannot read scenario" in result.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--driver", "foo"], "unknown driver 'foo'"),
        (["--driver", "baseline", "--dt", "0"], "--dt"),
        (["--driver", "baseline", "--dt", "5"], "--dt"),
        (["--driver", "baseline", "--seed", "abc"], "--seed"),
        (["--driver", "baseline", "--gps-noise", "-1"], "--gps-noise"),
        (["--driver", "baseline", "--tyre-hz", "0"], "--tyre-hz"),
    ],
)
def test_bad_arguments(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "out"
    result = invoke([str(write(tmp_path, small())), *args, "--out", str(out)])
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()


def test_nmpc_is_refused_while_not_registered(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delitem(DRIVERS, "nmpc", raising=False)
    out = tmp_path / "out"
    result = invoke([str(write(tmp_path, small())), "--driver", "nmpc", "--out", str(out)])
    assert result.exit_code == 2
    assert "driver 'nmpc' is not available yet" in result.output
    assert not out.exists()


def test_out_must_be_a_directory(tmp_path: Path) -> None:
    out = tmp_path / "file"
    out.write_text("x")
    result = invoke([str(write(tmp_path, small())), "--driver", "baseline", "--out", str(out)])
    assert result.exit_code == 2


def test_good_run_writes_the_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke(
        [
            str(write(tmp_path, small())),
            "--driver",
            "baseline,mtla",
            "--driver",
            "baseline",
            "--out",
            str(out),
            "--seed",
            "3",
            "--quiet",
        ]
    )
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [
        "baseline.csv",
        "mtla.csv",
        "report.html",
        "summary.json",
    ]
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == ["baseline", "mtla"]
    assert summary["baseline"]["run"]["seed"] == 3


def test_several_vehicles_get_one_csv_each(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("simulator.cli.DRIVERS", {"baseline": DRIVERS["baseline"]})
    data = small()
    data["vehicles"].append(
        {"id": "second", "start_s_m": 0.0, "start_time_s": 10.0, "v0_kmh": 30.0}
    )
    out = tmp_path / "out"
    result = invoke([str(write(tmp_path, data)), "--driver", "all", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.glob("*.csv")) == ["baseline-ego.csv", "baseline-second.csv"]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["baseline"]["vehicles"]) == {"ego", "second"}
    assert summary["baseline"]["stops"] == sum(
        v["stops"] for v in summary["baseline"]["vehicles"].values()
    )
    assert "baseline: stops" in result.output


def test_console_script_on_the_paper_road(tmp_path: Path) -> None:
    tla = Path(sys.executable).with_name("tla")
    out = tmp_path / "paper"
    proc = subprocess.run(
        [
            str(tla),
            "scenario",
            "run",
            str(PAPER_CORRIDOR),
            "--driver",
            "baseline",
            "--driver",
            "mtla",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "baseline: stops 3" in proc.stdout
    assert "mtla: stops 0, red crossings 0" in proc.stdout
    assert (out / "report.html").stat().st_size > 50_000
