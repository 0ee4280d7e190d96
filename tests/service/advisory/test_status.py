"""`tla status` against services on real Zenoh in this process (the advisory service, the
test's router standing in for a vehicle and a misbehaving stats replier)."""

import json

import pytest
from click.testing import CliRunner

from services.cli.status import collect_status, format_status, status
from services.contract import keys

from .harness import SITE, T0, Client, PaperRoad
from .test_service import StartAdvisory

pytestmark = pytest.mark.zenoh


def run_status(client: Client, *args: str) -> tuple[int, str]:
    result = CliRunner().invoke(
        status, ["--connect", client.endpoint, "--timeout", "1", *args], catch_exceptions=False
    )
    return result.exit_code, result.output


def test_status_lists_services_vehicles_and_counters(
    client: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    client.serve_map(paper.road, paper.signals(T0))
    start_advisory(instance="adv-a")
    start_advisory(instance="adv-b", shard=None)
    token = client.session.liveliness().declare_token(
        keys.ALIVE_VEHICLE.key(site=SITE, vehicle="car7")
    )
    try:
        client.gps(paper.fix("car7", 100.0, T0))
        client.session.put(keys.VEHICLE_GPS.key(site=SITE, vehicle="car7"), b"nope")
        client.collect()
        code, out = run_status(client, "--json")
        assert code == 0
        doc = json.loads(out)
        assert doc["site"] == SITE and doc["vehicles"] == ["car7"] and doc["errors"] == []
        assert sorted(doc["services"]["advisory"]) == ["adv-a", "adv-b"]
        for inst in doc["services"]["advisory"].values():
            assert inst["alive"] is True
            assert inst["stats"]["accepted"]["vehicle-gps"] == 1
            assert inst["stats"]["rejected"]["vehicle-gps"] == {"bad-json": 1}
        code, text = run_status(client)
        assert code == 0
        assert text.startswith("site demo: 2 service instance(s), 1 vehicle(s) alive")
        assert "advisory:\n  adv-a (alive)\n" in text
        assert "rejected: vehicle-gps bad-json 1" in text
        assert "vehicles: car7" in text
    finally:
        token.undeclare()


def test_nothing_alive_exits_1(client: Client) -> None:
    code, out = run_status(client)
    assert code == 1
    assert "nothing alive on site demo" in out
    code, out = run_status(client, "--site", "elsewhere", "--json")
    assert code == 1 and json.loads(out)["services"] == {}


def test_a_bad_stats_reply_is_an_error_line_not_a_crash(client: Client) -> None:
    key = keys.STATS.key(site=SITE, service="rogue", instance="r1")

    def answer(query: object) -> None:
        query.reply(key, b"{not stats", encoding="application/json")  # type: ignore[attr-defined]

    queryable = client.session.declare_queryable(key, answer)
    token = client.session.liveliness().declare_token(
        keys.ALIVE_SERVICE.key(site=SITE, service="rogue", instance="r1")
    )
    try:
        result = collect_status(client.session, SITE, 1.0)
        assert result.services["rogue"]["r1"].alive
        assert result.services["rogue"]["r1"].stats is None
        assert len(result.errors) == 1 and key in result.errors[0]
        text = format_status(result)
        assert "rogue:\n  r1 (alive)\n    no stats reply" in text and "error: " in text
    finally:
        token.undeclare()
        queryable.undeclare()


def test_bad_site_is_refused() -> None:
    result = CliRunner().invoke(status, ["--site", "a/b"])
    assert result.exit_code == 2 and "--site" in result.output


def test_nowhere_to_connect_is_a_clear_error() -> None:
    from tests.support.waiting import free_port  # noqa: PLC0415

    result = CliRunner().invoke(status, ["--connect", f"tcp/127.0.0.1:{free_port()}"])
    assert result.exit_code == 1
    assert "cannot open the Zenoh session" in result.output
