"""The friction estimator and the friction cells of a road (services.activemap.friction)."""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.activemap.core import cell_priors
from services.activemap.friction import (
    FrictionMap,
    add_report,
    decay,
    default_mu_of,
    estimate,
)
from services.common.rejects import MessageError
from services.contract import TyreSample
from services.contract.scenario import FrictionSpan, Scenario
from services.geometry import RoadGeometry, road_from_scenario
from services.geometry.road import geodetic_from_enu

TAU = 600.0


def test_estimate_matches_a_hand_computation() -> None:
    # Reports (mu 0.3, c 0.8, t 0) and (mu 0.5, c 0.5, t 600), half-life 600 s, prior 0.9 w 1.
    stats = add_report(None, 0.3, 0.8, 0.0, TAU)
    stats = add_report(stats, 0.5, 0.5, 600.0, TAU)
    # At T = 600: W = 0.8/2 + 0.5 = 0.9, M = 0.8/2*0.3 + 0.5*0.5 = 0.37.
    assert stats.weight == pytest.approx(0.9)
    assert stats.weighted_mu == pytest.approx(0.37)
    mu, conf = estimate(stats, 0.9, 1.0, 600.0, TAU)
    assert mu == pytest.approx((0.9 + 0.37) / 1.9)
    assert conf == pytest.approx(0.9 / 1.9)
    # 1200 s later the weights are quartered: W = 0.225, M = 0.0925.
    mu, conf = estimate(stats, 0.9, 1.0, 1800.0, TAU)
    assert mu == pytest.approx((0.9 + 0.0925) / 1.225)
    assert conf == pytest.approx(0.225 / 1.225)


def test_old_reports_fade_back_to_the_prior() -> None:
    stats = add_report(None, 0.2, 1.0, 0.0, TAU)
    mu_fresh, conf_fresh = estimate(stats, 0.9, 1.0, 0.0, TAU)
    mu_old, conf_old = estimate(stats, 0.9, 1.0, 100 * TAU, TAU)
    assert mu_fresh == pytest.approx(0.55)
    assert conf_fresh == pytest.approx(0.5)
    assert mu_old == pytest.approx(0.9, abs=1e-9)
    assert conf_old == pytest.approx(0.0, abs=1e-9)
    assert estimate(None, 0.7, 1.0, 5.0, TAU) == (0.7, 0.0)
    assert decay(TAU, TAU) == pytest.approx(0.5)


def test_a_report_older_than_the_cell_is_decayed_to_it() -> None:
    stats = add_report(None, 0.4, 1.0, 1000.0, TAU)
    stats = add_report(stats, 0.8, 1.0, 400.0, TAU)  # 600 s older: half weight
    assert (stats.weight, stats.weighted_mu, stats.t_ref) == pytest.approx((1.5, 0.8, 1000.0))


report_st = st.tuples(
    st.floats(min_value=0.0, max_value=1.5),
    st.floats(min_value=0.0, max_value=1.0),
    st.floats(min_value=0.0, max_value=5000.0),
)


@settings(max_examples=100, deadline=None)
@given(reports=st.lists(report_st, min_size=1, max_size=6), prior=st.floats(0.0, 1.5))
def test_estimate_is_order_free_and_bounded(
    reports: list[tuple[float, float, float]], prior: float
) -> None:
    """Any arrival order gives the same estimate; it lies between the prior and the reports;
    the confidence is in [0, 1)."""
    now = max(t for _, _, t in reports) + 10.0
    results = []
    for order in itertools.islice(itertools.permutations(reports), 6):
        stats = None
        for mu, c, t in order:
            stats = add_report(stats, mu, c, t, TAU)
        results.append(estimate(stats, prior, 1.0, now, TAU))
    for mu, conf in results:
        assert mu == pytest.approx(results[0][0], abs=1e-9)
        assert conf == pytest.approx(results[0][1], abs=1e-9)
        values = [prior] + [m for m, _, _ in reports]
        assert min(values) - 1e-9 <= mu <= max(values) + 1e-9
        assert 0.0 <= conf < 1.0


@pytest.fixture
def fmap(paper_scenario: Scenario) -> FrictionMap:
    road = road_from_scenario(paper_scenario)
    return FrictionMap(
        [road], {road.road_id: cell_priors(paper_scenario, road.length_m, 10.0)}, half_life_s=TAU
    )


def tyre_at(scenario: Scenario, s_m: float, mu: float, t: float, conf: float = 0.9) -> TyreSample:
    lat, lon, _ = RoadGeometry.from_road(road_from_scenario(scenario)).position_at(s_m)
    return TyreSample(vehicle_id="ego", timestamp=t, lat=lat, lon=lon, mu=mu, confidence=conf)


def test_reports_land_in_their_cell(fmap: FrictionMap, paper_scenario: Scenario) -> None:
    for k in range(5):
        assert fmap.add(tyre_at(paper_scenario, 505.0 + k, 0.3, 100.0 + k)) == ("corridor", 50)
    assert fmap.add(tyre_at(paper_scenario, 1500.0, 0.9, 106.0)) == ("corridor", 149)
    assert set(fmap.take_dirty()) == {("corridor", 50), ("corridor", 149)}
    assert fmap.take_dirty() == {}
    profile = fmap.profile("corridor", 105.0)
    assert profile.default_mu == 0.9 and profile.cell_m == 10.0
    low = next(c for c in profile.cells if c.from_m == 500.0)
    # Five reports mu 0.3 c 0.9 within 4 s (decay ~0.5 %) against the prior 0.9 w 1.
    assert low.mu == pytest.approx((0.9 + 4.5 * 0.3) / 5.5, abs=2e-3)
    assert low.confidence == pytest.approx(4.5 / 5.5, abs=2e-3)
    assert low.updated_at == 104.0
    assert profile.mu_at(507.0) == low.mu
    assert profile.mu_at(300.0) == 0.9


def test_off_road_reports_are_refused(fmap: FrictionMap, paper_scenario: Scenario) -> None:
    origin = paper_scenario.origin
    lat, lon = geodetic_from_enu(500.0, 100.0, origin)  # 100 m north of a road heading east
    with pytest.raises(MessageError) as info:
        fmap.add(
            TyreSample(vehicle_id="ego", timestamp=1.0, lat=lat, lon=lon, mu=0.1, confidence=1)
        )
    assert info.value.reason == "off-road"
    assert fmap.take_dirty() == {}
    assert fmap.profile("corridor", 1.0).cells == []


def test_scenario_friction_is_the_prior(paper_scenario: Scenario) -> None:
    wet = paper_scenario.model_copy(
        update={
            "friction": [
                FrictionSpan(from_m=0.0, to_m=1500.0, mu=0.9),
                FrictionSpan(from_m=600.0, to_m=800.0, mu=0.4),
            ]
        }
    )
    road = road_from_scenario(wet)
    priors = cell_priors(wet, road.length_m, 10.0)
    assert len(priors) == 150
    assert priors[59] == 0.9 and priors[60] == 0.4 and priors[79] == 0.4 and priors[80] == 0.9
    profile = FrictionMap([road], {road.road_id: priors}).profile(road.road_id, None)
    assert profile.default_mu == 0.9
    assert [c.from_m for c in profile.cells] == [600.0 + 10 * k for k in range(20)]
    assert all(c.mu == 0.4 and c.confidence == 0.0 for c in profile.cells)
    assert profile.mu_at(700.0) == 0.4 and profile.mu_at(850.0) == 0.9


def test_default_mu_is_the_most_common_prior() -> None:
    assert default_mu_of([0.9, 0.9, 0.4]) == 0.9
    assert default_mu_of([0.9, 0.4]) == 0.4  # a tie goes to the lower friction


def test_bad_configuration_is_refused(paper_scenario: Scenario) -> None:
    road = road_from_scenario(paper_scenario)
    with pytest.raises(ValueError, match="priors"):
        FrictionMap([road], {road.road_id: [0.9] * 3})
    with pytest.raises(ValueError, match="must be > 0"):
        FrictionMap([road], {road.road_id: [0.9] * 150}, half_life_s=0.0)
