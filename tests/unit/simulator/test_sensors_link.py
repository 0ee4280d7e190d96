"""Sensors (GPS, CAN, tyres), the position table, the friction map and the link."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.contract.scenario import Scenario, VehicleModel
from services.geometry.matching import MapMatcher
from services.geometry.road import RoadGeometry, enu_from_geodetic, road_from_scenario
from simulator.corridors import random_corridor
from simulator.energy import EnergyModel
from simulator.friction import FrictionMap
from simulator.link import Link
from simulator.sensors import GeoTable, SensorConfig, Sensors, period_steps


def _sensors(scenario: Scenario, config: SensorConfig, seed: int = 1) -> Sensors:
    geometry = RoadGeometry.from_road(road_from_scenario(scenario))
    return Sensors(
        config,
        "ego",
        geometry=geometry,
        energy=EnergyModel(VehicleModel()),
        dt_s=0.1,
        rng=np.random.default_rng(seed),
    )


def test_periods_are_quantized_to_the_step() -> None:
    assert period_steps(10.0, 0.1) == 1
    assert period_steps(1.0, 0.1) == 10
    assert period_steps(50.0, 0.1) == 1
    assert period_steps(4.0, 0.1) == 2  # 2.5 steps rounds to 2
    with pytest.raises(ValueError, match="gps_hz"):
        SensorConfig(gps_hz=0.0)
    with pytest.raises(ValueError, match="tyre_mu_noise"):
        SensorConfig(tyre_mu_noise=-1.0)


def test_rates_and_noise_free_gps_maps_back_to_s(paper_scenario: Scenario) -> None:
    sensors = _sensors(paper_scenario, SensorConfig(gps_hz=5.0, can_hz=10.0, tyre_hz=1.0))
    matcher = MapMatcher([sensors.geometry])
    counts = {"gps": 0, "can": 0, "tyre": 0}
    for k in range(100):
        s = 3.3 * k
        batch = sensors.sample(k, 0.1 * k, s_m=s, v_mps=11.0, a_mps2=0.0, force_n=300.0, mu=0.9)
        for name in counts:
            counts[name] += getattr(batch, name) is not None
        if batch.gps is not None:
            match = matcher.match(batch.gps.lat, batch.gps.lon, batch.gps.heading_deg, 11.0)
            assert match is not None and match.s_m == pytest.approx(s, abs=1e-3)
            assert batch.gps.heading_deg == pytest.approx(90.0)
    assert counts == {"gps": 50, "can": 100, "tyre": 10}


def test_gps_noise_has_the_configured_spread(paper_scenario: Scenario) -> None:
    sensors = _sensors(paper_scenario, SensorConfig(gps_noise_m=3.0), seed=7)
    north = []
    for k in range(2000):
        gps = sensors.sample(k, 0.1 * k, s_m=500.0, v_mps=10.0, a_mps2=0.0, force_n=0.0, mu=0.9).gps
        assert gps is not None
        north.append(enu_from_geodetic(gps.lat, gps.lon, sensors.geometry.origin)[1])
    # The road runs east: the north coordinate is pure noise.
    assert float(np.std(north)) == pytest.approx(3.0, rel=0.08)
    assert abs(float(np.mean(north))) < 0.3


def test_can_and_tyre_samples(paper_scenario: Scenario) -> None:
    sensors = _sensors(paper_scenario, SensorConfig(tyre_mu_noise=0.5), seed=3)
    mus = []
    for k in range(0, 500, 10):
        batch = sensors.sample(k, 0.1 * k, s_m=10.0, v_mps=10.0, a_mps2=0.5, force_n=1000.0, mu=1.4)
        assert batch.can is not None and batch.tyre is not None
        assert batch.can.motor_torque_nm is not None and batch.can.motor_speed_radps is not None
        assert batch.can.motor_torque_nm * batch.can.motor_speed_radps == pytest.approx(10_000.0)
        assert batch.can.speed_mps == 10.0 and batch.can.accel_mps2 == 0.5
        mus.append(batch.tyre.mu)
    assert max(mus) <= 1.5 and min(mus) >= 0.0 and len(set(mus)) > 10


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000), f=st.floats(0.0, 1.0), de=st.floats(-25, 25), dn=st.floats(-25, 25)
)
def test_geo_table_matches_the_exact_conversion(seed: int, f: float, de: float, dn: float) -> None:
    geometry = RoadGeometry.from_road(road_from_scenario(random_corridor(seed)))
    table = GeoTable(geometry)
    s = f * geometry.length_m
    east, north, _ = geometry.enu_at(s)
    lat, lon = table.latlon(s, east + de, north + dn)
    e2, n2 = enu_from_geodetic(lat, lon, geometry.origin)
    assert abs(e2 - east - de) < 2e-4 and abs(n2 - north - dn) < 2e-4


def test_friction_map_follows_the_scenario() -> None:
    for seed in range(20):
        scenario = random_corridor(seed)
        fmap = FrictionMap(scenario)
        xs = np.linspace(0.0, scenario.road.length_m - 1e-6, 400)
        for x in xs:
            assert fmap.mu_at(float(x)) == scenario.mu_at(float(x))
        a, b = sorted(np.random.default_rng(seed).uniform(0, scenario.road.length_m, 2))
        inside = [scenario.mu_at(float(x)) for x in np.linspace(a, b, 2000)]
        assert fmap.min_between(a, b) <= min(inside)
        profile = fmap.to_profile()
        for x in xs:  # the profile never claims more grip than there is
            assert profile.mu_at(float(x)) <= scenario.mu_at(float(x))


def test_link_latency_order_and_loss() -> None:
    link: Link[int] = Link(0.010, 0.0, np.random.default_rng(0))
    for k in range(5):
        assert link.send(0.1 * k, k)
    got = link.receive(0.205)
    assert [x for _, x in got] == [0, 1]
    assert [t for t, _ in got] == pytest.approx([0.01, 0.11])
    got = link.receive(0.21)
    assert [x for _, x in got] == [2] and got[0][0] == pytest.approx(0.21)
    assert [x for _, x in link.receive(10.0)] == [3, 4]
    assert link.stats.delivered == 5 and link.stats.lost == 0
    lossy: Link[int] = Link(0.0, 0.2, np.random.default_rng(42))
    kept = sum(lossy.send(0.0, k) for k in range(10_000))
    assert lossy.stats.lost == 10_000 - kept
    assert lossy.stats.lost / 10_000 == pytest.approx(0.2, abs=0.015)
    again: Link[int] = Link(0.0, 0.2, np.random.default_rng(42))
    assert sum(again.send(0.0, k) for k in range(10_000)) == kept  # seeded: the same losses
    with pytest.raises(ValueError, match="loss"):
        Link(0.0, 1.0, np.random.default_rng(0))
