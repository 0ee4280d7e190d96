"""`tla bench e2e` smoke test: tiny fleet, short levels, as a subprocess; numbers not judged."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]

TLA = Path(sys.executable).parent / "tla"


def test_bench_e2e_runs_and_reports_json(tmp_path: Path) -> None:
    args = [str(TLA), "bench", "e2e", "--json", "--modes", "mtla", "--mtla-levels", "1,3"]
    args += ["--no-search", "--duration", "1", "--warmup", "0.5", "--drain", "0.3"]
    result = subprocess.run(
        args, capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["router"].startswith(("zenohd", "python router-mode"))
    levels = doc["mtla"]["levels"]
    assert [lv["vehicles"] for lv in levels] == [1, 3]
    for lv in levels:
        assert lv["mode"] == "mtla" and lv["fixes"] == lv["vehicles"] * 10
        assert lv["answered"] + lv["superseded"] + lv["lost"] == lv["fixes"]
        assert lv["answered"] > 0 and lv["p50_ms"] is not None
        assert isinstance(lv["served"], bool)
    assert "search" not in doc["mtla"] and "nmpc" not in doc


def test_bench_e2e_python_router_fallback_is_labelled(tmp_path: Path) -> None:
    args = [str(TLA), "bench", "e2e", "--json", "--modes", "mtla", "--mtla-levels", "2"]
    args += ["--no-search", "--duration", "0.5", "--warmup", "0.3", "--drain", "0.3"]
    args += ["--router", "python", "--workers", "0"]
    result = subprocess.run(
        args, capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["router"] == "python router-mode zenoh session"
    assert doc["mtla"]["levels"][0]["answered"] > 0


def test_bench_e2e_refuses_bad_levels() -> None:
    result = subprocess.run(
        [str(TLA), "bench", "e2e", "--mtla-levels", "1,x"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2 and "comma-separated integers" in result.stderr
