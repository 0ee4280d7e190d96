"""`VehicleAdvisor`: localization, speed from CAN or GPS, MTLA wiring, road changes, NMPC mode."""

import itertools

import pytest

from services.advisory.engine import DEFAULT_CAN_MAX_AGE_S, EngineConfig, VehicleAdvisor
from services.advisory.mtla import advise_mtla
from services.advisory.site_map import SiteMap
from services.common.signal_timing import signal_state_from_plan
from services.contract import (
    Advisory,
    CanSample,
    GpsSample,
    LatLon,
    Reason,
    Road,
    SignalRef,
    SpeedLimitSegment,
)
from services.contract.scenario import KMH, Scenario
from services.geometry import RoadGeometry, road_from_scenario
from services.geometry.road import geodetic_from_enu

T0 = 1_050.0
"""Site time of the signal states, s: a cycle start of every plan (TL1 turns green)."""
VEHICLE = "v1"


@pytest.fixture
def site(paper_scenario: Scenario) -> SiteMap:
    road = road_from_scenario(paper_scenario)
    site = SiteMap()
    site.update(road)
    for sig in paper_scenario.signals:
        site.update(signal_state_from_plan(sig.id, road.road_id, sig.s_m, sig.plan(), T0))
    return site


@pytest.fixture
def geometry(paper_scenario: Scenario) -> RoadGeometry:
    return RoadGeometry.from_road(road_from_scenario(paper_scenario))


def fix_at(
    geometry: RoadGeometry, s_m: float, t_s: float, speed_mps: float | None = None
) -> GpsSample:
    lat, lon, heading = geometry.position_at(s_m)
    return GpsSample(
        vehicle_id=VEHICLE,
        timestamp=t_s,
        lat=lat,
        lon=lon,
        heading_deg=heading,
        speed_mps=speed_mps,
    )


def can_at(t_s: float, speed_mps: float, accel: float | None = None) -> CanSample:
    return CanSample(vehicle_id=VEHICLE, timestamp=t_s, speed_mps=speed_mps, accel_mps2=accel)


def without_timing(advisory: Advisory) -> dict[str, object]:
    return advisory.model_dump(exclude={"compute_ms"})


def test_decision_is_the_mtla_at_the_matched_state(site: SiteMap, geometry: RoadGeometry) -> None:
    """One fix: map-matched abscissa, CAN speed, the sample's time; the same as calling the MTLA."""
    advisor = VehicleAdvisor(VEHICLE, EngineConfig())
    advisor.on_can(can_at(T0 + 2.0, 9.0))
    fix = fix_at(geometry, 120.0, T0 + 2.05, speed_mps=12.0)
    advisory = advisor.decide(site, fix)
    corridor = site.corridor("corridor", fix.timestamp)
    match = site.matcher().match(fix.lat, fix.lon, fix.heading_deg, 9.0)
    assert corridor is not None and match is not None
    assert match.s_m == pytest.approx(120.0, abs=0.01)
    expected = advise_mtla(corridor, match.s_m, 9.0, fix.timestamp).to_advisory(
        VEHICLE, fix.timestamp, 0.0, road_id="corridor"
    )
    assert without_timing(advisory) == without_timing(expected)
    assert advisory.timestamp == advisory.sample_timestamp == fix.timestamp
    assert advisory.mode == "mtla" and advisory.road_id == "corridor"
    assert advisory.reason == Reason.OK.value and advisory.v_adm_mps is not None


def test_compute_ms_is_the_decision_time_on_its_clock(
    site: SiteMap, geometry: RoadGeometry
) -> None:
    ticks = itertools.count()
    advisor = VehicleAdvisor(VEHICLE, EngineConfig(), clock=lambda: 0.0025 * next(ticks))
    advisory = advisor.decide(site, fix_at(geometry, 100.0, T0, 10.0))
    assert advisory.compute_ms == pytest.approx(2.5)
    off = advisor.decide(site, fix_at(geometry, 100.0, T0, 10.0).model_copy(update={"lat": 45.6}))
    assert off.compute_ms == pytest.approx(2.5)


def test_off_road_fix(site: SiteMap, geometry: RoadGeometry) -> None:
    advisor = VehicleAdvisor(VEHICLE, EngineConfig())
    on = advisor.decide(site, fix_at(geometry, 250.0, T0, 10.0))
    assert on.reason == Reason.OK.value and advisor.previous is not None
    # 100 m north of the road (lateral limit 15 m).
    east, north, _ = geometry.enu_at(250.0)
    lat, lon = geodetic_from_enu(east, north + 100.0, geometry.origin)
    far = GpsSample(vehicle_id=VEHICLE, timestamp=T0 + 0.1, lat=lat, lon=lon, heading_deg=90.0)
    off = advisor.decide(site, far)
    assert off.warning == "none" and off.reason == Reason.OFF_ROAD.value
    assert off.road_id is None and off.v_ref_mps is None and off.targets == []
    assert off.sample_timestamp == T0 + 0.1 and off.mode == "mtla"
    assert advisor.previous is None, "off the road, nothing of the last plan is kept"
    wrong_way = fix_at(geometry, 250.0, T0 + 0.2, 10.0).model_copy(update={"heading_deg": 270.0})
    assert advisor.decide(site, wrong_way).reason == Reason.OFF_ROAD.value


def test_speed_from_can_when_recent_else_gps_else_last(geometry: RoadGeometry) -> None:
    advisor = VehicleAdvisor(VEHICLE, EngineConfig())
    fix = fix_at(geometry, 100.0, T0, speed_mps=12.0)
    assert advisor.speed_and_accel(fix) == (12.0, 0.0), "no CAN yet: the fix's speed"
    advisor.on_can(can_at(T0 - DEFAULT_CAN_MAX_AGE_S, 8.0, accel=0.5))
    assert advisor.speed_and_accel(fix) == (8.0, 0.5), "CAN at the age limit is used"
    advisor.on_can(can_at(T0 - 0.5, 7.0))
    assert advisor.speed_and_accel(fix) == (7.0, 0.0), "no accel on the bus: 0"
    advisor.on_can(can_at(T0 - 0.9, 5.0))
    assert advisor.speed_and_accel(fix) == (7.0, 0.0), "an older CAN sample is ignored"
    later = fix_at(geometry, 110.0, T0 - 0.5 + DEFAULT_CAN_MAX_AGE_S + 0.01, speed_mps=11.0)
    assert advisor.speed_and_accel(later) == (11.0, 0.0), "CAN too old: the fix's speed"
    no_speed = fix_at(geometry, 110.0, T0 + 5.0)
    assert advisor.speed_and_accel(no_speed) == (0.0, 0.0), "nothing known: 0"
    advisor.last_speed_mps = 6.0
    assert advisor.speed_and_accel(no_speed) == (6.0, 0.0), "else the last known speed"


def test_decide_uses_and_remembers_the_speed(site: SiteMap, geometry: RoadGeometry) -> None:
    advisor = VehicleAdvisor(VEHICLE, EngineConfig(can_max_age_s=0.2))
    advisor.on_can(can_at(T0, 40 * KMH))
    advisor.decide(site, fix_at(geometry, 100.0, T0 + 0.1))
    assert advisor.previous is not None and advisor.previous.v_mps == pytest.approx(40 * KMH)
    advisor.decide(site, fix_at(geometry, 101.0, T0 + 1.0))  # CAN too old, fix has no speed
    assert advisor.previous.v_mps == pytest.approx(40 * KMH)
    advisor.decide(site, fix_at(geometry, 102.0, T0 + 1.1, speed_mps=5.0))
    assert advisor.previous.v_mps == 5.0


def perpendicular_road(paper_road: Road) -> Road:
    """A 1000 m road heading north, 3 km east of the paper road's start, with one light."""
    origin = LatLon(lat=paper_road.origin.lat - 0.005, lon=paper_road.origin.lon + 0.04)
    end = geodetic_from_enu(0.0, 1000.0, origin)
    return Road(
        road_id="north",
        length_m=1000.0,
        origin=origin,
        polyline=[(origin.lat, origin.lon), end],
        speed_limit=[SpeedLimitSegment(from_m=0.0, to_m=1000.0, limit_mps=50 * KMH)],
        min_speed_mps=20 * KMH,
        signals=[SignalRef(signal_id="N1", s_m=900.0)],
    )


def test_a_road_change_resets_the_previous_decision(
    site: SiteMap, geometry: RoadGeometry, paper_scenario: Scenario
) -> None:
    """The activation latch (and hysteresis) never carries over from one road to another."""
    north = perpendicular_road(road_from_scenario(paper_scenario))
    site.update(north)
    plan = paper_scenario.signals[0].plan()
    site.update(signal_state_from_plan("N1", "north", 900.0, plan, T0))
    north_geometry = RoadGeometry.from_road(north)

    def on_north(s_m: float, t_s: float) -> GpsSample:
        lat, lon, heading = north_geometry.position_at(s_m)
        return GpsSample(
            vehicle_id=VEHICLE, timestamp=t_s, lat=lat, lon=lon, heading_deg=heading, speed_mps=10
        )

    # Control: on the same road, once active (N1 within 500 m) it stays active (latch).
    latched = VehicleAdvisor(VEHICLE, EngineConfig())
    assert latched.decide(site, on_north(500.0, T0)).reason != Reason.INACTIVE.value
    assert latched.decide(site, on_north(300.0, T0 + 0.1)).reason != Reason.INACTIVE.value

    # Active on the paper road (TL1 within 500 m), then on the north road 600 m before N1.
    advisor = VehicleAdvisor(VEHICLE, EngineConfig())
    first = advisor.decide(site, fix_at(geometry, 100.0, T0, 10.0))
    assert first.road_id == "corridor" and first.reason != Reason.INACTIVE.value
    moved = advisor.decide(site, on_north(300.0, T0 + 0.1))
    assert moved.road_id is None or moved.road_id == "north"
    assert moved.reason == Reason.INACTIVE.value
    assert advisor.previous_road == "north"


def test_stale_spat_at_the_sample_time(site: SiteMap, geometry: RoadGeometry) -> None:
    advisor = VehicleAdvisor(VEHICLE, EngineConfig())
    fresh = advisor.decide(site, fix_at(geometry, 100.0, T0 + site.spat_timeout_s, 10.0))
    assert fresh.reason != Reason.STALE_SPAT.value and fresh.v_ref_mps is not None
    stale = advisor.decide(site, fix_at(geometry, 101.0, T0 + site.spat_timeout_s + 0.1, 10.0))
    assert stale.warning == "none" and stale.reason == Reason.STALE_SPAT.value
    assert stale.road_id == "corridor"


def test_nmpc_mode_answers_with_a_profile(site: SiteMap, geometry: RoadGeometry) -> None:
    """Mode nmpc: the optimizer (one real CasADi solver) refines the MTLA decision."""
    from services.advisory.engine_nmpc import nmpc_optimizer_factory  # noqa: PLC0415

    make = nmpc_optimizer_factory()
    advisor = VehicleAdvisor(VEHICLE, EngineConfig(mode="nmpc"), make(VEHICLE))
    advisor.on_can(can_at(T0, 40 * KMH, accel=0.0))
    advisory = advisor.decide(site, fix_at(geometry, 150.0, T0 + 0.05))
    assert advisory.mode == "nmpc"
    assert advisory.profile is not None and len(advisory.profile.v_mps) > 1
    assert advisory.profile.v_mps[0] == pytest.approx(40 * KMH, abs=1e-6)
    assert advisory.sample_timestamp == T0 + 0.05 and advisory.road_id == "corridor"
    assert advisory.compute_ms > 0.0
    off = advisor.decide(site, fix_at(geometry, 150.0, T0 + 0.1).model_copy(update={"lat": 45.6}))
    assert off.mode == "nmpc" and off.reason == Reason.OFF_ROAD.value
