"""The HMI's pure state core (`hmi.state`), fed with the paper corridor's messages."""

import pytest

from hmi.sample_data import CorridorSample, Patch
from hmi.state import NO_ADVISORY, STALE_ADVICE, SiteState, effective_advice
from services.contract import ServiceStats, keys
from services.contract.scenario import Scenario

NOW = 1_700_000_000.0
"""Local receive time of the first message (UNIX s); site time runs from 0 (simulated)."""


@pytest.fixture
def sample(paper_scenario: Scenario) -> CorridorSample:
    return CorridorSample(paper_scenario)


@pytest.fixture
def state(sample: CorridorSample) -> SiteState:
    st = SiteState("demo", instance="me", stale_after_s=2.0)
    st.on_road(sample.road, NOW)
    for sig in sample.signal_states(0.0):
        st.on_signal(sig, NOW, live=False)
    st.on_friction(sample.friction(0.0, patches=[Patch(700.0, 850.0, 0.45)]), NOW)
    return st


def test_effective_advice_rule(sample: CorridorSample) -> None:
    adv = sample.advisory("ego", 1.0, 10.0, "green", v_ref_mps=12.0)
    assert effective_advice(None, None, 2.0) == ("none", NO_ADVISORY)
    assert effective_advice(adv, 0.5, 2.0) == ("green", "ok")
    assert effective_advice(adv, 2.5, 2.0) == ("none", STALE_ADVICE)


def test_site_clock_follows_vehicle_messages(state: SiteState, sample: CorridorSample) -> None:
    state.on_gps(sample.gps("ego", 12.0, 100.0, 11.0), NOW + 3.0)
    assert state.site_time(NOW + 4.0) == pytest.approx(13.0)


def test_advisory_localises_and_drives_the_warning(
    state: SiteState, sample: CorridorSample
) -> None:
    t = 10.0
    state.on_advisory(sample.advisory("ego", t, 120.0, "green", v_ref_mps=13.0), NOW)
    view = state.vehicle_view("ego", NOW + 0.5)
    assert view is not None
    assert (view.warning, view.reason) == ("green", "ok")
    assert (view.road_id, view.s_m, view.localised_by) == ("corridor", 120.0, "advisory")
    assert view.advised_speed_mps == 13.0
    assert view.advised_path_kind == "v-ref" and view.advised_path[0] == (t, 120.0)
    # Lights ahead: TL1 at 300 m first, with its state and next switch from its events.
    assert [la.signal_id for la in view.lights_ahead] == ["TL1", "TL2", "TL3"]
    first = view.lights_ahead[0]
    assert first.distance_m == pytest.approx(180.0)
    assert (first.state_now, first.next_switch_at) == ("green", 40.0)
    assert first.target is not None and first.target.signal_id == "TL1"
    # Later the advice goes stale: the driver sees no advice, with the reason.
    late = state.vehicle_view("ego", NOW + 2.5)
    assert late is not None
    assert (late.warning, late.reason, late.stale) == ("none", STALE_ADVICE, True)
    assert late.advised_speed_mps is None


def test_gps_is_map_matched_without_advisory(state: SiteState, sample: CorridorSample) -> None:
    state.on_gps(sample.gps("v2", 5.0, 420.0, 10.0), NOW)
    view = state.vehicle_view("v2", NOW)
    assert view is not None
    assert view.localised_by == "gps" and view.road_id == "corridor"
    assert view.s_m == pytest.approx(420.0, abs=0.5)
    assert (view.speed_mps, view.speed_source) == (10.0, "gps")
    assert (view.warning, view.reason) == ("none", NO_ADVISORY)
    assert [la.signal_id for la in view.lights_ahead] == ["TL2", "TL3", "TL4"]


def test_gps_far_from_the_road_is_off_road(state: SiteState, sample: CorridorSample) -> None:
    fix = sample.gps("v3", 5.0, 420.0, 10.0).model_copy(update={"lat": 45.6})
    state.on_gps(fix, NOW)
    view = state.vehicle_view("v3", NOW)
    assert view is not None
    assert (view.localised_by, view.s_m, view.lights_ahead) == ("off-road", None, [])


def test_can_speed_wins_while_fresh(state: SiteState, sample: CorridorSample) -> None:
    state.on_gps(sample.gps("ego", 1.0, 10.0, 10.0), NOW)
    state.on_can(sample.can("ego", 1.0, 10.5), NOW)
    view = state.vehicle_view("ego", NOW + 1.0)
    assert view is not None and (view.speed_mps, view.speed_source) == (10.5, "can")


def test_trajectory_from_advisories(state: SiteState, sample: CorridorSample) -> None:
    for k in range(20):
        t = 0.5 * k
        state.on_advisory(sample.advisory("ego", t, 5.5 * k, "none"), NOW + t)
    view = state.vehicle_view("ego", NOW + 10.0)
    assert view is not None
    assert len(view.trajectory) == 20
    assert view.trajectory[0] == (0.0, 0.0) and view.trajectory[-1] == (9.5, 5.5 * 19)


def test_signal_views_stale_and_expired(state: SiteState, sample: CorridorSample) -> None:
    for sig in sample.signal_states(0.0, stale=["TL3"]):
        state.on_signal(sig, NOW)
    views = {v.signal_id: v for v in state.signal_views(NOW)}
    assert views["TL3"].stale and views["TL3"].published_stale
    assert not views["TL1"].stale
    # A long time later every listed phase has ended: expired, hence stale.
    later = {v.signal_id: v for v in state.signal_views(NOW + 10_000.0)}
    assert all(v.expired and v.stale for v in later.values())
    health = state.health_view(NOW)
    assert health.signals_stale == ["TL3"] and health.signals_fresh == ["TL1", "TL2", "TL4"]


def test_timeline_accumulates_past_phases(state: SiteState, sample: CorridorSample) -> None:
    for t in (0.0, 50.0, 100.0):
        for sig in sample.signal_states(t):
            state.on_signal(sig, NOW + t, live=False)
    tl1 = next(v for v in state.signal_views(NOW + 100.0) if v.signal_id == "TL1")
    assert tl1.timeline[0].start == 0.0 and tl1.timeline[0].state == "green"
    assert [p.state for p in tl1.timeline[:3]] == ["green", "red", "green"]


def test_alive_tokens_and_stats(state: SiteState) -> None:
    assert state.on_alive(keys.ALIVE_VEHICLE.key(site="demo", vehicle="ego"), True, NOW)
    assert state.on_alive(
        keys.ALIVE_SERVICE.key(site="demo", service="activemap", instance="a"), True, NOW
    )
    assert not state.on_alive("tla/demo/alive/x", True, NOW)
    assert not state.on_alive(keys.ALIVE_VEHICLE.key(site="other", vehicle="ego"), True, NOW)
    stats = ServiceStats(
        service="activemap",
        instance="a",
        timestamp=NOW,
        accepted={"spat-ingest": 10},
        rejected={"spat-ingest": {"invalid": 2, "older-than-current": 1}},
    )
    state.on_stats(stats, NOW)
    state.on_stats(
        stats.model_copy(update={"service": "hmi", "instance": "me"}), NOW
    )  # own: ignored
    own = ServiceStats(
        service="hmi", instance="me", timestamp=NOW, rejected={"vehicle-gps": {"bad-json": 4}}
    )
    health = state.health_view(NOW + 1.0, own)
    assert [(s.service, s.alive, s.rejected_total) for s in health.services] == [
        ("activemap", True, 3)
    ]
    assert health.hmi.rejected == {"vehicle-gps": {"bad-json": 4}}
    assert health.rejected_total == 7
    assert health.vehicles_alive == ["ego"]
    state.on_alive(keys.ALIVE_VEHICLE.key(site="demo", vehicle="ego"), False, NOW)
    assert state.health_view(NOW).vehicles_alive == []


def test_superseded_fixes_are_not_counted_as_rejected() -> None:
    """The advisory's superseded fixes (load shedding) are counted apart from bad input."""
    state = SiteState("demo", instance="me")
    state.on_alive(keys.ALIVE_SERVICE.key(site="demo", service="advisory", instance="a"), True, NOW)
    state.on_stats(
        ServiceStats(
            service="advisory",
            instance="a",
            timestamp=NOW,
            accepted={"vehicle-gps": 100},
            rejected={"vehicle-gps": {"superseded": 30, "bad-json": 2}},
        ),
        NOW,
    )
    health = state.health_view(NOW)
    (advisory,) = health.services
    assert (advisory.rejected_total, advisory.superseded_total) == (2, 30)
    assert advisory.rejected == {"vehicle-gps": {"superseded": 30, "bad-json": 2}}
    assert (health.rejected_total, health.superseded_total) == (2, 30)


def test_silent_vehicles_are_forgotten_and_bounded(sample: CorridorSample) -> None:
    st = SiteState("demo", forget_after_s=60.0, max_vehicles=3)
    for k in range(5):
        st.on_can(sample.can(f"v{k}", float(k), 5.0), NOW + k)
    assert st.vehicle_ids == ["v2", "v3", "v4"]
    st.prune(NOW + 63.5)
    assert st.vehicle_ids == ["v4"]


def test_site_view_holds_everything(state: SiteState, sample: CorridorSample) -> None:
    state.on_advisory(sample.advisory("ego", 1.0, 20.0, "red", v_ref_mps=8.0), NOW)
    view = state.site_view(NOW)
    assert view.map.roads[0].road_id == "corridor"
    assert [s.signal_id for s in view.map.signals] == ["TL1", "TL2", "TL3", "TL4"]
    mus = {c.from_m: c.mu for c in view.map.friction[0].cells}
    assert mus[700.0] == 0.45 and mus[0.0] == 0.9
    assert [v.vehicle_id for v in view.vehicles] == ["ego"]
    page = state.vehicle_page("ego", NOW)
    assert page.vehicle is not None and page.vehicle.warning == "red"
    assert page.vehicle.trajectory == []
    assert state.vehicle_page("nobody", NOW).vehicle is None
