"""`tla bench hmi` through the real `tla` command group (numbers printed, never asserted)."""

import json

from click.testing import CliRunner

from services.cli import cli


def test_bench_hmi_prints_the_numbers() -> None:
    result = CliRunner().invoke(
        cli, ["bench", "hmi", "--json", "--vehicles", "1,2", "--history-s", "5"]
    )
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    assert [f["vehicles"] for f in doc["fleets"]] == [1, 2]
    # About 5 s of 10 Hz advisories and GPS fixes per vehicle (both ends of the range).
    one, two = (f["messages"] for f in doc["fleets"])
    assert 100 <= one <= 102 and two == 2 * one
    assert all(f["site_snapshot_bytes"] > 0 for f in doc["fleets"])


def test_bench_hmi_refuses_bad_fleet_sizes() -> None:
    result = CliRunner().invoke(cli, ["bench", "hmi", "--vehicles", "1,zero"])
    assert result.exit_code == 2
    assert "--vehicles" in result.output
