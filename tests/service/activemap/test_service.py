"""The active map over real Zenoh: two sessions in this process on loopback, multicast off."""

import itertools
import json
import queue
import time
from collections.abc import Callable

import pytest

from services.common.signal_timing import spat_from_plan
from services.common.zenoh_io import put_model
from services.contract import (
    FrictionProfile,
    GpsSample,
    Road,
    SignalState,
    SpatUpdate,
    SpeedLimitUpdate,
    SpeedLimitZone,
    TyreSample,
    decode,
    keys,
)
from services.contract.scenario import KMH, Scenario
from services.geometry import RoadGeometry, road_from_scenario
from services.geometry.road import geodetic_from_enu
from tests.support.waiting import wait_until

from .harness import SITE, Client, RunningMap

pytestmark = pytest.mark.zenoh

ROAD_KEY = keys.MAP_ROAD.key(site=SITE, road="corridor")
FRICTION_KEY = keys.MAP_FRICTION.key(site=SITE, road="corridor")
LIMIT_KEY = keys.LIMIT_INGEST.key(site=SITE, road="corridor")
TYRE_KEY = keys.VEHICLE_TYRE.key(site=SITE, vehicle="ego")
GPS_KEY = keys.VEHICLE_GPS.key(site=SITE, vehicle="ego")


def signal_key(signal: str) -> str:
    return keys.MAP_SIGNAL.key(site=SITE, signal=signal)


def spat_key(signal: str) -> str:
    return keys.SPAT_INGEST.key(site=SITE, signal=signal)


def spat(scenario: Scenario, signal: str, t: float) -> SpatUpdate:
    plan = next(s for s in scenario.signals if s.id == signal).plan()
    return spat_from_plan(signal, plan, t)


def tyre(scenario: Scenario, s_m: float, mu: float, t: float) -> TyreSample:
    lat, lon, _ = RoadGeometry.from_road(road_from_scenario(scenario)).position_at(s_m)
    return TyreSample(vehicle_id="ego", timestamp=t, lat=lat, lon=lon, mu=mu, confidence=0.9)


def gps(t: float) -> GpsSample:
    return GpsSample(vehicle_id="ego", timestamp=t, lat=45.503, lon=9.157, heading_deg=90.0)


StartMap = Callable[..., RunningMap]


def test_get_returns_the_whole_map(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    start_map()
    roads = client.get(f"tla/{SITE}/map/road/*", Road)
    assert roads == {ROAD_KEY: road_from_scenario(paper_scenario)}
    signals = client.get(f"tla/{SITE}/map/signal/*", SignalState)
    assert set(signals) == {signal_key(s) for s in ("TL1", "TL2", "TL3", "TL4")}
    for key, state in signals.items():
        assert state.stale and state.events == [] and key.endswith(state.signal_id)
    assert [signals[signal_key(s)].s_m for s in ("TL1", "TL2", "TL3", "TL4")] == [
        300.0,
        650.0,
        1000.0,
        1350.0,
    ]
    friction = client.get(FRICTION_KEY, FrictionProfile)[FRICTION_KEY]
    assert friction.cells == [] and friction.default_mu == 0.9
    everything = client.get_any(keys.map_all(SITE))
    assert everything == {**roads, **signals, FRICTION_KEY: friction}


def test_spat_gives_a_signal_state_that_goes_stale(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    start_map(spat_timeout_s=2.0)
    client.drain()
    put_model(client.session, spat_key("TL2"), spat(paper_scenario, "TL2", 1000.0))
    state = client.next_published(signal_key("TL2"), SignalState, lambda s: not s.stale)
    # TL2: offset 18, green 35, red 40 -> at 1000 s (u = 982 mod 75 = 7): green [993, 1028)
    assert [(e.state, e.start, e.end) for e in state.events[:3]] == [
        ("green", 993.0, 1028.0),
        ("red", 1028.0, 1068.0),
        ("green", 1068.0, 1103.0),
    ]
    assert sum(1 for e in state.events if e.end is not None and e.end > 1000.0) >= 3
    assert state.timestamp == 1000.0 and state.received_at == 1000.0
    assert client.get(signal_key("TL2"), SignalState)[signal_key("TL2")] == state

    # Vehicle samples move the site clock: 2.5 s later the signal is stale (timer publishes).
    put_model(client.session, GPS_KEY, gps(1001.5))
    put_model(client.session, GPS_KEY, gps(1002.5))
    stale = client.next_published(signal_key("TL2"), SignalState, lambda s: s.stale)
    assert stale.timestamp == 1000.0
    wait_until(lambda: client.get(signal_key("TL2"), SignalState)[signal_key("TL2")].stale)

    # A new SPaT makes it fresh again: at 1028.5 s red is current.
    put_model(client.session, spat_key("TL2"), spat(paper_scenario, "TL2", 1028.5))
    fresh = client.next_published(
        signal_key("TL2"), SignalState, lambda s: not s.stale and s.timestamp == 1028.5
    )
    assert (fresh.events[0].state, fresh.events[0].start) == ("red", 1028.0)


def test_tyre_reports_lower_the_friction_where_they_were(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    running = start_map()
    client.drain()
    for k in range(10):
        put_model(client.session, TYRE_KEY, tyre(paper_scenario, 702.0 + 0.5 * k, 0.25, 500 + k))
    profile = client.next_published(
        FRICTION_KEY,
        FrictionProfile,
        lambda p: bool(p.cells) and p.cells[0].updated_at == 509.0,
    )
    assert [c.from_m for c in profile.cells] == [700.0]
    cell = profile.cells[0]
    assert cell.mu < 0.35 and cell.updated_at == 509.0
    assert profile.mu_at(705.0) == cell.mu
    assert profile.mu_at(300.0) == 0.9
    # Off-road reports are counted and dropped.
    lat, lon = geodetic_from_enu(700.0, 200.0, paper_scenario.origin)
    off = TyreSample(vehicle_id="ego", timestamp=520.0, lat=lat, lon=lon, mu=0.05, confidence=1)
    put_model(client.session, TYRE_KEY, off)
    wait_until(lambda: client.stats().rejected.get("vehicle-tyre", {}).get("off-road") == 1)
    assert client.stats().accepted["vehicle-tyre"] == 10
    assert client.get(FRICTION_KEY, FrictionProfile)[FRICTION_KEY] == profile
    assert running.service.counters.rejected("vehicle-tyre") == 1


def test_friction_publications_are_rate_limited_but_not_lost(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    start_map(friction_interval_s=0.4)
    client.drain()
    for k in range(40):
        put_model(client.session, TYRE_KEY, tyre(paper_scenario, 55.0, 0.3, 100.0 + 0.01 * k))
    profiles: list[tuple[float, FrictionProfile]] = []
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        try:
            sample = client.published.get(timeout=0.05)
        except queue.Empty:
            continue
        if str(sample.key_expr) == FRICTION_KEY:
            profile = decode(FrictionProfile, sample.payload.to_bytes(), str(sample.encoding))
            profiles.append((time.monotonic(), profile))
    # The first report publishes at once, the rest wait for the 0.4 s interval: no more than
    # one publication per interval, and the last one holds every report.
    assert 2 <= len(profiles) <= 3
    gaps = [b - a for (a, _), (b, _) in itertools.pairwise(profiles)]
    assert all(gap >= 0.3 for gap in gaps), gaps
    last = profiles[-1][1]
    assert last.cells[0].updated_at == pytest.approx(100.39)
    assert last.cells[0].confidence == pytest.approx(36 / 37, abs=1e-3)


def test_speed_limit_zones_republish_the_road(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    start_map()
    client.drain()
    zone = SpeedLimitZone(from_m=400.0, to_m=600.0, limit_mps=30 * KMH, until=2000.0)
    put_model(
        client.session,
        LIMIT_KEY,
        SpeedLimitUpdate(road_id="corridor", timestamp=1000.0, zones=[zone]),
    )
    road = client.next_published(ROAD_KEY, Road, lambda r: len(r.speed_limit) == 3)
    assert [(s.from_m, s.to_m) for s in road.speed_limit] == [(0, 400), (400, 600), (600, 1500)]
    assert road.limit_at(500.0) == pytest.approx(30 * KMH)
    # The zone expires on the site clock.
    put_model(client.session, GPS_KEY, gps(2000.0))
    expired = client.next_published(ROAD_KEY, Road, lambda r: len(r.speed_limit) == 1)
    assert expired == road_from_scenario(paper_scenario)


def test_garbage_is_counted_and_the_map_stays_right(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    start_map()
    client.drain()
    s = client.session
    good = spat(paper_scenario, "TL1", 1000.0)
    put_model(s, spat_key("TL1"), good)
    good_state = client.next_published(signal_key("TL1"), SignalState, lambda st: not st.stale)
    good_tyre = tyre(paper_scenario, 100.0, 0.4, 1000.5)
    put_model(s, TYRE_KEY, good_tyre)
    client.next_published(FRICTION_KEY, FrictionProfile, lambda p: len(p.cells) == 1)
    wait_until(lambda: client.stats().accepted.get("vehicle-tyre") == 1)
    map_before = {
        **client.get(f"tla/{SITE}/map/signal/*", SignalState),
        **client.get(f"tla/{SITE}/map/road/*", Road),
        **client.get(f"tla/{SITE}/map/friction/*", FrictionProfile),
    }

    json_spat = json.loads(good.model_dump_json())
    ingest = {
        spat_key("TL1"): json_spat,
        LIMIT_KEY: {"road_id": "corridor", "timestamp": 1000.0, "zones": []},
        TYRE_KEY: json.loads(good_tyre.model_dump_json()),
        GPS_KEY: json.loads(gps(1000.0).model_dump_json()),
    }
    bad_values = {
        spat_key("TL1"): {**json_spat, "events": [{"state": "purple", "min_end": 1.0}]},
        LIMIT_KEY: {"road_id": "corridor", "timestamp": 1.0, "zones": [{"from_m": -5}]},
        TYRE_KEY: {**ingest[TYRE_KEY], "mu": 3.0},
        GPS_KEY: {**ingest[GPS_KEY], "lat": 123.0},
    }
    id_field = {spat_key("TL1"): "signal_id", LIMIT_KEY: "road_id"}
    for key, payload in ingest.items():
        s.put(key, b"\x00\xffnot json at all")  # bad-json
        s.put(key, json.dumps(payload), encoding="text/plain")  # bad-encoding
        s.put(key, json.dumps(bad_values[key]), encoding="application/json")  # invalid
        field = id_field.get(key, "vehicle_id")
        s.put(key, json.dumps({**payload, field: "someone-else"}))  # id-mismatch
    put_model(s, spat_key("TL1"), spat(paper_scenario, "TL1", 999.0))  # older-than-current
    unknown = spat(paper_scenario, "TL1", 1001.0).model_copy(update={"signal_id": "TL9"})
    put_model(s, spat_key("TL9"), unknown)  # unknown-signal
    end_before_start = {"state": "green", "start": 5.0, "min_end": 1.0}
    s.put(spat_key("TL1"), json.dumps({**json_spat, "events": [end_before_start]}))  # invalid

    expected = {"bad-json": 1, "bad-encoding": 1, "invalid": 1, "id-mismatch": 1}
    want = {
        "spat-ingest": {**expected, "invalid": 2, "older-than-current": 1, "unknown-signal": 1},
        "limit-ingest": expected,
        "vehicle-tyre": expected,
        "vehicle-gps": expected,
    }
    wait_until(lambda: client.stats().rejected == want)
    stats = client.stats()
    assert stats.accepted == {"spat-ingest": 1, "vehicle-tyre": 1}
    assert stats.service == "activemap" and stats.instance == "test"
    map_after = {
        **client.get(f"tla/{SITE}/map/signal/*", SignalState),
        **client.get(f"tla/{SITE}/map/road/*", Road),
        **client.get(f"tla/{SITE}/map/friction/*", FrictionProfile),
    }
    assert map_after == map_before
    assert map_after[signal_key("TL1")] == good_state
    # And the service still takes good messages.
    put_model(s, spat_key("TL1"), spat(paper_scenario, "TL1", 1001.0))
    client.next_published(signal_key("TL1"), SignalState, lambda st: st.timestamp == 1001.0)


def test_restart_on_the_same_database_keeps_friction_and_limits(
    client: Client, start_map: StartMap, paper_scenario: Scenario
) -> None:
    first = start_map()
    client.drain()
    for k in range(6):
        put_model(client.session, TYRE_KEY, tyre(paper_scenario, 1203.0, 0.3, 800.0 + k))
    put_model(
        client.session,
        LIMIT_KEY,
        SpeedLimitUpdate(
            road_id="corridor",
            timestamp=800.0,
            zones=[SpeedLimitZone(from_m=1100.0, to_m=1300.0, limit_mps=8.0)],
        ),
    )
    client.next_published(ROAD_KEY, Road, lambda r: len(r.speed_limit) == 3)
    profile = client.next_published(
        FRICTION_KEY, FrictionProfile, lambda p: bool(p.cells) and p.cells[0].updated_at == 805.0
    )
    road = client.get(ROAD_KEY, Road)[ROAD_KEY]
    first.stop()
    wait_until(lambda: client.get_any(keys.map_all(SITE)) == {})

    start_map()
    restored = client.get(FRICTION_KEY, FrictionProfile)[FRICTION_KEY]
    assert restored == profile
    assert restored.cells[0].from_m == 1200.0 and restored.cells[0].mu < 0.5
    assert client.get(ROAD_KEY, Road)[ROAD_KEY] == road
    signals = client.get(f"tla/{SITE}/map/signal/*", SignalState)
    assert len(signals) == 4 and all(s.stale for s in signals.values())
