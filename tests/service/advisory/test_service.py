"""The advisory service over real Zenoh: two sessions in this process on loopback, multicast off."""

import json
import time
from collections.abc import Callable, Iterator

import pytest
import zenoh

from services.activemap.core import ActiveMap, MapConfig
from services.activemap.service import ActiveMapService
from services.activemap.store import MapStore
from services.advisory.engine import EngineConfig
from services.advisory.sharding import Shard
from services.common.runner import BackgroundService
from services.common.signal_timing import spat_from_plan
from services.contract import CanSample, Reason, ServiceStats, keys
from services.contract.scenario import Scenario
from tests.support.waiting import wait_until

from .harness import (
    SITE,
    T0,
    TIMEOUT_S,
    Client,
    PaperRoad,
    RunningAdvisory,
    session_config,
)

pytestmark = pytest.mark.zenoh

StartAdvisory = Callable[..., RunningAdvisory]


def gps_key(vehicle: str) -> str:
    return keys.VEHICLE_GPS.key(site=SITE, vehicle=vehicle)


def rejected(stats: ServiceStats, pattern: str, reason: str) -> int:
    return stats.rejected.get(pattern, {}).get(reason, 0)


@pytest.fixture
def mapped(client: Client, paper: PaperRoad) -> Client:
    """The client serves the paper road's map with fresh signal states at T0."""
    client.serve_map(paper.road, paper.signals(T0))
    return client


@pytest.fixture
def active_map(client: Client, paper_scenario: Scenario) -> Iterator[Callable[[], None]]:
    """Start the real active map of the paper road (in this process) on demand."""
    runners: list[tuple[BackgroundService, zenoh.Session, MapStore]] = []

    def start() -> None:
        session = zenoh.open(session_config(connect=client.endpoint))
        store = MapStore(":memory:")
        core = ActiveMap.from_scenario(paper_scenario, MapConfig(spat_timeout_s=10.0))
        service = ActiveMapService(session, core, store, site=SITE, instance="map", tick_s=0.05)
        runner = BackgroundService(service.run, "activemap").start()
        runners.append((runner, session, store))
        assert service.ready.wait(TIMEOUT_S)
        wait_until(lambda: client.alive("activemap", "map"))
        client.wait_matching(keys.SPAT_INGEST.key(site=SITE, signal="TL1"))
        for sig in paper_scenario.signals:
            client.put(
                keys.SPAT_INGEST.key(site=SITE, signal=sig.id),
                spat_from_plan(sig.id, sig.plan(), T0),
            )

    yield start
    for runner, session, store in runners:
        runner.stop()
        session.close()
        store.close()


@pytest.mark.parametrize("workers", [0, 2], ids=["inline", "2-workers"])
def test_one_advisory_per_gps_sample(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory, workers: int
) -> None:
    running = start_advisory(workers=workers)
    fixes = [paper.fix("car1", 50.0 + 1.1 * k, T0 + 0.1 * k) for k in range(10)]
    for fix in fixes:
        mapped.can(CanSample(vehicle_id="car1", timestamp=fix.timestamp, speed_mps=11.0))
        mapped.gps(fix)
        time.sleep(0.02)
    got = mapped.collect()
    assert [a.sample_timestamp for a in got] == [f.timestamp for f in fixes]
    for advisory in got:
        assert advisory.vehicle_id == "car1" and advisory.mode == "mtla"
        assert advisory.timestamp == advisory.sample_timestamp, "now is the sample's time"
        assert advisory.road_id == "corridor" and advisory.reason == Reason.OK.value
        assert advisory.compute_ms >= 0.0
    stats = mapped.stats("test")
    assert stats.service == "advisory" and stats.instance == "test"
    assert stats.accepted["vehicle-gps"] == 10 and stats.accepted["vehicle-can"] == 10
    assert stats.accepted["vehicle-advisory"] == 10
    assert stats.rejected == {}
    assert running.service.vehicles == ["car1"]


def test_map_from_the_initial_get(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    """The map was there before the service: it asks for it once at start."""
    running = start_advisory()
    assert running.service.site_map.ready
    mapped.gps(paper.fix("car1", 100.0, T0))
    assert mapped.next_advisory("car1").road_id == "corridor"
    stats = mapped.stats("test")
    assert stats.accepted["map-road"] == 1 and stats.accepted["map-signal"] == 4


def test_no_map_then_the_real_active_map_arrives(
    client: Client,
    paper: PaperRoad,
    start_advisory: StartAdvisory,
    active_map: Callable[[], None],
) -> None:
    """Started before the active map: `no-map`, then advice as soon as the map is published."""
    start_advisory()
    client.gps(paper.fix("car1", 100.0, T0))
    first = client.next_advisory("car1")
    assert first.warning == "none" and first.reason == Reason.NO_MAP.value
    active_map()
    t = T0 + 0.1

    def advised() -> bool:
        nonlocal t
        t += 0.1
        client.gps(paper.fix("car1", 100.0, t))
        return client.next_advisory("car1").reason not in (Reason.NO_MAP, Reason.STALE_SPAT)

    wait_until(advised)


def test_the_map_is_fetched_when_an_active_map_token_appears(
    client: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    """The map's start-up puts can be lost (a new session may publish before it knows our
    subscribers): an active map's token appearing makes the service get the map. Here the map
    is only ever answered to gets, never put."""
    running = start_advisory()
    assert not running.service.site_map.ready
    client.serve_map(paper.road, paper.signals(T0))
    time.sleep(0.2)
    assert not running.service.site_map.ready, "nothing was put"
    token = client.session.liveliness().declare_token(
        keys.ALIVE_SERVICE.key(site=SITE, service="activemap", instance="late")
    )
    try:
        wait_until(lambda: running.service.site_map.ready)
        client.gps(paper.fix("car1", 100.0, T0))
        assert client.next_advisory("car1").reason == Reason.OK.value
    finally:
        token.undeclare()


def test_the_active_map_first_then_the_service(
    client: Client,
    paper: PaperRoad,
    start_advisory: StartAdvisory,
    active_map: Callable[[], None],
) -> None:
    active_map()
    time.sleep(0.2)  # the SPaT reaches the map, which publishes fresh signal states
    start_advisory()
    client.gps(paper.fix("car1", 100.0, T0 + 0.5))
    advisory = client.next_advisory("car1")
    assert advisory.road_id == "corridor" and advisory.reason == Reason.OK.value


def test_id_mismatch_is_refused_and_nothing_is_published(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    start_advisory()
    mapped.gps(paper.fix("impostor", 100.0, T0), vehicle="car1")
    mapped.can(CanSample(vehicle_id="impostor", timestamp=T0, speed_mps=3.0))  # key is ok
    mapped.put(
        keys.VEHICLE_CAN.key(site=SITE, vehicle="car1"),
        CanSample(vehicle_id="impostor", timestamp=T0, speed_mps=3.0),
    )
    wait_until(lambda: rejected(mapped.stats("test"), "vehicle-gps", "id-mismatch") == 1)
    wait_until(lambda: rejected(mapped.stats("test"), "vehicle-can", "id-mismatch") == 1)
    assert mapped.collect(quiet_s=0.3) == []
    mapped.gps(paper.fix("car1", 100.0, T0 + 0.1))
    answered = mapped.next_advisory()
    assert answered.vehicle_id == "car1" and answered.sample_timestamp == T0 + 0.1


def test_garbage_on_vehicle_keys_is_counted_never_fatal(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    start_advisory()
    session = mapped.session
    good = json.loads(paper.fix("car1", 100.0, T0).model_dump_json())
    session.put(gps_key("car1"), b"\xff\xfe not json", encoding="application/json")
    session.put(gps_key("car1"), b"{", encoding="application/json")
    session.put(gps_key("car1"), json.dumps({**good, "lat": 123.0}), encoding="application/json")
    session.put(gps_key("car1"), json.dumps(good), encoding="text/csv")
    session.put(keys.VEHICLE_CAN.key(site=SITE, vehicle="car1"), b"[]", encoding="application/json")
    session.delete(gps_key("car1"))
    stats: ServiceStats | None = None

    def counted() -> bool:
        nonlocal stats
        stats = mapped.stats("test")
        return sum(stats.rejected.get("vehicle-gps", {}).values()) == 5

    wait_until(counted)
    assert stats is not None
    assert rejected(stats, "vehicle-gps", "bad-json") == 2
    assert rejected(stats, "vehicle-gps", "invalid") == 1
    assert rejected(stats, "vehicle-gps", "bad-encoding") == 1
    assert rejected(stats, "vehicle-gps", "bad-kind") == 1
    assert rejected(stats, "vehicle-can", "invalid") == 1
    assert "vehicle-gps" not in stats.accepted
    mapped.gps(paper.fix("car1", 100.0, T0 + 0.1))
    assert mapped.next_advisory("car1").sample_timestamp == T0 + 0.1


def test_a_shard_serves_only_its_vehicles(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    running = start_advisory(shard=Shard(1, 3))
    fleet = [f"car{k}" for k in range(30)]
    mine = {v for v in fleet if Shard(1, 3).owns(v)}
    assert 0 < len(mine) < len(fleet)
    for v in fleet:
        mapped.gps(paper.fix(v, 100.0, T0))
    got = mapped.collect()
    assert sorted(a.vehicle_id for a in got) == sorted(mine)
    assert running.service.vehicles == sorted(mine)
    assert mapped.stats("test").accepted["vehicle-gps"] == len(mine)


@pytest.mark.parametrize("workers", [0, 1], ids=["inline", "1-worker"])
def test_a_burst_keeps_only_the_newest_unserved_fix(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory, workers: int
) -> None:
    """Fixes arriving faster than they are served replace each other (counted `superseded`):
    every fix is either answered or superseded, answers come in order, the newest is answered."""
    start_advisory(workers=workers)
    n = 200
    fixes = [paper.fix("car1", 50.0 + 0.05 * k, T0 + 0.001 * k) for k in range(n)]
    for fix in fixes:
        mapped.gps(fix)
    got = mapped.collect(quiet_s=0.5)
    stamps = [a.sample_timestamp for a in got]
    assert stamps == sorted(set(stamps)), "at most one answer per fix, in order"
    assert stamps[-1] == fixes[-1].timestamp, "the newest fix is always answered"
    stats = mapped.stats("test")
    superseded = rejected(stats, "vehicle-gps", "superseded")
    assert stats.accepted["vehicle-gps"] == n
    assert len(got) + superseded == n
    assert stats.accepted["vehicle-advisory"] == len(got)


def test_an_actor_is_dropped_when_its_vehicle_token_goes(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    running = start_advisory(vehicle_timeout_s=60.0)
    token = mapped.session.liveliness().declare_token(
        keys.ALIVE_VEHICLE.key(site=SITE, vehicle="car1")
    )
    mapped.gps(paper.fix("car1", 100.0, T0))
    mapped.gps(paper.fix("car2", 100.0, T0))
    mapped.collect()
    assert running.service.vehicles == ["car1", "car2"]
    token.undeclare()
    wait_until(lambda: running.service.vehicles == ["car2"])


def test_a_silent_vehicle_is_dropped(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    running = start_advisory(vehicle_timeout_s=0.3)
    mapped.gps(paper.fix("car1", 100.0, T0))
    mapped.next_advisory("car1")
    assert running.service.vehicles == ["car1"]
    wait_until(lambda: running.service.vehicles == [], timeout_s=3.0)
    mapped.gps(paper.fix("car1", 101.0, T0 + 0.1))
    assert mapped.next_advisory("car1").sample_timestamp == T0 + 0.1, "a new actor serves it"


def test_stale_spat_is_judged_at_the_sample_time(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    """States stamped T0: fresh for samples up to T0 + timeout, `stale-spat` after; a fresh
    state brings the advice back."""
    start_advisory(spat_timeout_s=2.0)
    mapped.gps(paper.fix("car1", 100.0, T0 + 2.0))
    assert mapped.next_advisory("car1").reason == Reason.OK.value
    mapped.gps(paper.fix("car1", 110.0, T0 + 2.5))
    stale = mapped.next_advisory("car1")
    assert stale.warning == "none" and stale.reason == Reason.STALE_SPAT.value
    mapped.update_map(*paper.signals(T0 + 2.4))
    time.sleep(0.1)
    mapped.gps(paper.fix("car1", 111.0, T0 + 2.6))
    assert mapped.next_advisory("car1").reason == Reason.OK.value


def test_an_off_road_fix(mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory) -> None:
    start_advisory()
    fix = paper.fix("car1", 100.0, T0).model_copy(update={"lat": paper.road.origin.lat + 0.01})
    mapped.gps(fix)
    advisory = mapped.next_advisory("car1")
    assert advisory.warning == "none" and advisory.reason == Reason.OFF_ROAD.value
    assert advisory.sample_timestamp == T0


def test_liveliness_token_and_stats_follow_the_service(
    mapped: Client, start_advisory: StartAdvisory
) -> None:
    running = start_advisory(instance="adv-7")
    assert mapped.alive("advisory", "adv-7")
    assert mapped.stats("adv-7").instance == "adv-7"
    running.stop()
    wait_until(lambda: not mapped.alive("advisory", "adv-7"))
    key = keys.STATS.key(site=SITE, service="advisory", instance="adv-7")
    assert [r for r in mapped.session.get(key, timeout=0.5) if r.ok is not None] == []


def test_nmpc_mode_answers_with_a_profile(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    start_advisory(config=EngineConfig(mode="nmpc"))
    mapped.can(CanSample(vehicle_id="car1", timestamp=T0, speed_mps=11.0, accel_mps2=0.0))
    time.sleep(0.05)
    mapped.gps(paper.fix("car1", 100.0, T0 + 0.05))
    advisory = mapped.next_advisory("car1", timeout_s=15.0)
    assert advisory.mode == "nmpc" and advisory.road_id == "corridor"
    assert advisory.profile is not None and len(advisory.profile.v_mps) > 1
    assert advisory.reason == Reason.OK.value


def test_workers_must_be_positive(mapped: Client) -> None:
    from services.advisory.service import AdvisoryService  # noqa: PLC0415

    with pytest.raises(ValueError, match="workers must be >= 0"):
        AdvisoryService(mapped.session, site=SITE, instance="x", workers=-1)


def test_no_fix_is_decided_with_a_can_sample_older_than_the_one_sent_before_it(
    mapped: Client, paper: PaperRoad, start_advisory: StartAdvisory
) -> None:
    """CAN then GPS, back to back, speeds rising: the intake files them in the order received,
    so a decision uses the CAN sample sent just before its fix, or a newer one (one that came
    in before the fix was served), never an older one. The speeds are admissible, so v_ref
    is the speed used."""
    start_advisory(workers=2)
    speeds = [11.0 + 0.005 * k for k in range(100)]
    for k, v in enumerate(speeds):
        t = T0 + 0.01 * k
        mapped.can(CanSample(vehicle_id="car1", timestamp=t, speed_mps=v))
        mapped.gps(paper.fix("car1", 100.0 + 0.1 * k, t, speed_mps=None))
        time.sleep(0.002)
    got = mapped.collect(quiet_s=0.5)
    assert got and got[-1].sample_timestamp == T0 + 0.01 * 99
    for advisory in got:
        k = round((advisory.sample_timestamp - T0) / 0.01)
        assert advisory.warning == "none" and advisory.v_ref_mps is not None
        assert advisory.v_ref_mps >= speeds[k], (k, advisory.v_ref_mps)
    assert got[-1].v_ref_mps == speeds[-1]
