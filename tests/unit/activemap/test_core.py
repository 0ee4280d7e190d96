"""The active map's state without Zenoh (services.activemap.core and .clock)."""

import pytest

from services.activemap.clock import MessageClock
from services.activemap.core import ActiveMap, MapConfig
from services.common.rejects import MessageError
from services.common.signal_timing import spat_from_plan
from services.contract import GpsSample, SpeedLimitUpdate, SpeedLimitZone, TyreSample
from services.contract.scenario import Scenario
from services.geometry import RoadGeometry, road_from_scenario


def test_clock_is_the_newest_message_time() -> None:
    clock = MessageClock(max_ahead_s=60.0)
    assert clock.now is None
    clock.check(1e9)  # the first message is trusted
    assert clock.advance(100.0) == 100.0
    assert clock.advance(90.0) == 100.0  # never backwards
    clock.check(160.0)
    with pytest.raises(MessageError) as info:
        clock.check(160.5)
    assert info.value.reason == "future-timestamp"
    with pytest.raises(ValueError):
        MessageClock(0.0)


def gps(t: float) -> GpsSample:
    return GpsSample(vehicle_id="ego", timestamp=t, lat=45.503, lon=9.156, heading_deg=90.0)


def test_vehicle_samples_make_a_silent_signal_stale(paper_scenario: Scenario) -> None:
    amap = ActiveMap.from_scenario(paper_scenario, MapConfig(spat_timeout_s=2.0))
    assert all(s.stale for s in amap.signals().values())
    plan = paper_scenario.signals[0].plan()
    amap.on_spat(spat_from_plan("TL1", plan, 1000.0))
    assert not amap.signals()["TL1"].stale
    assert amap.signals()["TL2"].stale
    amap.on_gps(gps(1001.9))
    assert not amap.signals()["TL1"].stale
    amap.on_gps(gps(1002.5))
    assert amap.now == 1002.5
    assert amap.signals()["TL1"].stale
    amap.on_spat(spat_from_plan("TL1", plan, 1003.0))
    assert not amap.signals()["TL1"].stale


def test_a_wild_timestamp_cannot_poison_the_clock(paper_scenario: Scenario) -> None:
    amap = ActiveMap.from_scenario(paper_scenario, MapConfig(max_ahead_s=300.0))
    amap.on_gps(gps(1000.0))
    with pytest.raises(MessageError, match="ahead of the site clock"):
        amap.on_gps(gps(1e12))
    with pytest.raises(MessageError):
        amap.on_spat(spat_from_plan("TL1", paper_scenario.signals[0].plan(), 1e12))
    assert amap.now == 1000.0
    assert amap.spat.current("TL1") is None


def test_rejected_tyre_report_leaves_clock_and_cells(paper_scenario: Scenario) -> None:
    amap = ActiveMap.from_scenario(paper_scenario)
    off = TyreSample(vehicle_id="ego", timestamp=50.0, lat=45.6, lon=9.156, mu=0.1, confidence=1)
    with pytest.raises(MessageError, match="off the road"):
        amap.on_tyre(off)
    assert amap.now is None
    lat, lon, _ = RoadGeometry.from_road(road_from_scenario(paper_scenario)).position_at(42.0)
    on = TyreSample(vehicle_id="ego", timestamp=50.0, lat=lat, lon=lon, mu=0.2, confidence=1)
    assert amap.on_tyre(on) == ("corridor", 4)
    assert amap.now == 50.0
    assert [c.from_m for c in amap.friction("corridor").cells] == [40.0]


def test_speed_limits_apply_on_the_site_clock(paper_scenario: Scenario) -> None:
    amap = ActiveMap.from_scenario(paper_scenario)
    amap.on_limit(
        SpeedLimitUpdate(
            road_id="corridor",
            timestamp=5.0,
            zones=[SpeedLimitZone(from_m=100.0, to_m=200.0, limit_mps=5.0, until=20.0)],
        )
    )
    assert amap.now is None  # limits do not move the clock
    assert amap.roads()["corridor"].limit_at(150.0) == 5.0
    amap.on_gps(gps(20.0))
    assert amap.roads()["corridor"].limit_at(150.0) == pytest.approx(50 / 3.6)
