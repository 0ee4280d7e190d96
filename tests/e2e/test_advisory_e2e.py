"""The advisory service in its own process, seen from an outside Zenoh client (see `outside`)."""

import json
import signal
import statistics
import time
import uuid

import pytest

from .conftest import Deployment
from .outside import Json, can, gps, wait_until

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]

SPEED = 11.0
"""Speed the test vehicles drive at, m/s (just under the 50 km/h limit)."""


def new_id(prefix: str = "car") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def drive(
    dep: Deployment,
    vehicle: str,
    n: int,
    *,
    site: str = "demo",
    s0: float = 60.0,
    period_s: float = 0.1,
    left_m: float = 0.0,
) -> list[tuple[float, float]]:
    """Publish CAN then GPS at 10 Hz for `n` fixes; returns (monotonic put time, timestamp)."""
    road = dep.road
    sent = []
    for k in range(n):
        t = time.time()
        lat, lon = road.latlon(s0 + SPEED * period_s * k, left_m)
        dep.outside.put(f"tla/{site}/vehicle/{vehicle}/can", can(vehicle, t, SPEED))
        put_at = time.monotonic()
        dep.outside.put(
            f"tla/{site}/vehicle/{vehicle}/gps",
            gps(vehicle, lat, lon, t, heading=road.heading_deg, speed=SPEED),
        )
        sent.append((put_at, t))
        time.sleep(period_s)
    return sent


def stats(dep: Deployment, instance: str, site: str = "demo") -> Json:
    return dep.outside.stats(site, "advisory", instance)


def rejected(doc: Json, pattern: str, reason: str) -> int:
    return int(doc.get("rejected", {}).get(pattern, {}).get(reason, 0))


def test_a_new_vehicle_gets_one_advisory_per_fix_in_time(deployment: Deployment) -> None:
    """Every fix is answered once, in order, on the vehicle's key. Latency (put -> received) is
    checked loosely: the median under 100 ms and none over 1 s, because these cores are shared
    and noisy; `tla bench e2e` measures it properly."""
    vehicle = new_id()
    sent = drive(deployment, vehicle, 20)
    got = deployment.outside.advisories_for(vehicle)
    assert [a["sample_timestamp"] for _, a in got] == [t for _, t in sent]
    latencies = [received - put for (received, _), (put, _) in zip(got, sent, strict=True)]
    assert statistics.median(latencies) < 0.1, latencies
    assert max(latencies) < 1.0, latencies
    for _, advisory in got:
        assert advisory["vehicle_id"] == vehicle and advisory["mode"] == "mtla"
        assert advisory["road_id"] == "corridor"
        assert advisory["reason"] in ("ok", "no-feasible"), advisory
        assert advisory["timestamp"] == advisory["sample_timestamp"]
        assert advisory["compute_ms"] >= 0.0
    s = [a["s_m"] for _, a in got]
    assert s[0] == pytest.approx(60.0, abs=0.05) and s == sorted(s)


def test_garbage_on_vehicle_keys_is_counted_never_fatal(deployment: Deployment) -> None:
    outside, vehicle = deployment.outside, new_id("junk")
    before = stats(deployment, "adv-demo")
    key = f"tla/demo/vehicle/{vehicle}/gps"
    outside.put(key, b"\x00\x01garbage")
    outside.put(key, "{}")
    outside.put(key, json.dumps({"vehicle_id": vehicle, "timestamp": "soon"}))
    outside.put(key, "lat=1,lon=2", encoding="text/plain")
    outside.put(f"tla/demo/vehicle/{vehicle}/can", "[1, 2, 3]")

    def reasons(doc: Json) -> dict[str, int]:
        return {
            r: rejected(doc, "vehicle-gps", r) - rejected(before, "vehicle-gps", r)
            for r in ("bad-json", "invalid", "bad-encoding")
        }

    wait_until(lambda: sum(reasons(stats(deployment, "adv-demo")).values()) == 4)
    after = stats(deployment, "adv-demo")
    assert reasons(after) == {"bad-json": 1, "invalid": 2, "bad-encoding": 1}
    assert (
        rejected(after, "vehicle-can", "invalid") == rejected(before, "vehicle-can", "invalid") + 1
    )
    assert deployment.advisory.running
    assert outside.advisories_for(vehicle, quiet_s=0.2) == []
    sent = drive(deployment, vehicle, 2)
    assert [a["sample_timestamp"] for _, a in outside.advisories_for(vehicle)] == [
        t for _, t in sent
    ]


def test_an_id_mismatch_between_key_and_payload_is_refused(deployment: Deployment) -> None:
    outside = deployment.outside
    keyed, claimed = new_id("key"), new_id("payload")
    before = rejected(stats(deployment, "adv-demo"), "vehicle-gps", "id-mismatch")
    lat, lon = deployment.road.latlon(100.0)
    fix = gps(claimed, lat, lon, time.time(), heading=deployment.road.heading_deg, speed=SPEED)
    outside.put(f"tla/demo/vehicle/{keyed}/gps", fix)
    wait_until(
        lambda: rejected(stats(deployment, "adv-demo"), "vehicle-gps", "id-mismatch") == before + 1
    )
    got = outside.advisories_for(keyed, quiet_s=0.3) + outside.advisories_for(claimed, quiet_s=0.1)
    assert got == []


def test_an_off_road_fix_is_answered_off_road(deployment: Deployment) -> None:
    vehicle = new_id("lost")
    drive(deployment, vehicle, 1, left_m=200.0)
    [(_, advisory)] = deployment.outside.advisories_for(vehicle)
    assert advisory["warning"] == "none" and advisory["reason"] == "off-road"


def test_an_actor_is_dropped_when_its_liveliness_token_goes(deployment: Deployment) -> None:
    vehicle = new_id("leaving")
    token = deployment.outside.session.liveliness().declare_token(
        f"tla/demo/alive/vehicle/{vehicle}"
    )
    drive(deployment, vehicle, 2)
    assert len(deployment.outside.advisories_for(vehicle)) == 2
    line = f"vehicle {vehicle}: actor dropped (its liveliness token went away)"
    assert not deployment.advisory.has_line(line)
    token.undeclare()
    deployment.advisory.wait_for_line(line, timeout_s=5.0)


def test_two_shards_serve_every_vehicle_exactly_once(deployment: Deployment) -> None:
    outside, road = deployment.outside, deployment.road
    fleet = [new_id("fleet") for _ in range(40)]
    base = {i: stats(deployment, i, "quiet")["accepted"].get("vehicle-advisory", 0)
            for i in ("shard-0", "shard-1")}  # fmt: skip
    t = time.time()
    for k, vehicle in enumerate(fleet):
        lat, lon = road.latlon(20.0 + 10.0 * k)
        outside.put(
            f"tla/quiet/vehicle/{vehicle}/gps", gps(vehicle, lat, lon, t, heading=90.0, speed=SPEED)
        )
    seen: dict[str, int] = {}
    deadline = time.monotonic() + 10.0
    while sum(seen.values()) < len(fleet) and time.monotonic() < deadline:
        for vehicle in fleet:
            seen[vehicle] = seen.get(vehicle, 0) + len(outside.advisories_for(vehicle, 0.01))
    time.sleep(0.3)
    for vehicle in fleet:
        seen[vehicle] += len(outside.advisories_for(vehicle, 0.01))
    assert seen == dict.fromkeys(fleet, 1)
    served = {i: stats(deployment, i, "quiet")["accepted"].get("vehicle-advisory", 0) - base[i]
              for i in ("shard-0", "shard-1")}  # fmt: skip
    assert sum(served.values()) == len(fleet)
    assert min(served.values()) > 0, served


def test_stale_spat_gives_no_warning_with_reason_stale_spat(deployment: Deployment) -> None:
    """Site `quiet` gets SPaT only from this test: none yet (the active map says stale), then
    fresh SPaT (advice), then fixes 8 s later with no new SPaT (stale again)."""
    outside, road = deployment.outside, deployment.road
    vehicle = new_id("stale")
    lat, lon = road.latlon(150.0)

    def advise_at(t: float) -> Json:
        outside.put(
            f"tla/quiet/vehicle/{vehicle}/gps", gps(vehicle, lat, lon, t, heading=90.0, speed=SPEED)
        )
        [(_, advisory)] = outside.advisories_for(vehicle)
        return advisory

    now = time.time()
    first = advise_at(now)
    assert (first["warning"], first["reason"]) == ("none", "stale-spat")
    for sig in road.signals:
        outside.put(f"tla/quiet/ingest/spat/{sig['id']}", road.spat(sig, now, deployment.epoch))
    wait_until(lambda: advise_at(time.time())["reason"] != "stale-spat", 5.0, "fresh advice")
    later = advise_at(time.time() + 8.0)
    assert (later["warning"], later["reason"]) == ("none", "stale-spat")


def test_nmpc_mode_answers_with_a_profile(deployment: Deployment) -> None:
    vehicle = new_id("opt")
    drive(deployment, vehicle, 3, site="opt")
    got = deployment.outside.advisories_for(vehicle, quiet_s=1.0)
    assert len(got) == 3
    for _, advisory in got:
        assert advisory["mode"] == "nmpc" and advisory["road_id"] == "corridor"
        profile = advisory["profile"]
        assert profile is not None and profile["dt_s"] > 0
        assert len(profile["v_mps"]) == len(profile["a_mps2"]) > 1


def test_killing_the_advisory_and_starting_another_resumes_advice(
    deployment: Deployment,
) -> None:
    vehicle = new_id("resume")
    drive(deployment, vehicle, 2)
    assert len(deployment.outside.advisories_for(vehicle)) == 2
    old = deployment.processes.pop("adv-demo")
    old.proc.send_signal(signal.SIGKILL)
    assert old.stop() == -signal.SIGKILL
    deployment.processes["adv-demo-killed"] = old
    wait_until(lambda: "tla/demo/alive/advisory/adv-demo" not in deployment.outside.alive("demo"))
    drive(deployment, vehicle, 2)
    assert deployment.outside.advisories_for(vehicle, quiet_s=0.3) == [], "nobody serves now"
    deployment.start_advisory("adv-demo", "demo")
    deployment.wait_ready("demo", "advisory", "adv-demo")
    deployment.wait_serving("demo")
    sent = drive(deployment, vehicle, 3, s0=120.0)
    got = deployment.outside.advisories_for(vehicle)
    assert [a["sample_timestamp"] for _, a in got] == [t for _, t in sent]
    assert all(a["road_id"] == "corridor" for _, a in got), "the new one has the map"
