"""`SiteMap`: newest signal state wins, staleness judged at the sample's time, derived caches."""

import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.advisory.site_map import DEFAULT_SPAT_TIMEOUT_S, SiteMap
from services.common.signal_timing import signal_state_from_plan
from services.contract import (
    FrictionCell,
    FrictionProfile,
    LatLon,
    Road,
    SignalState,
    SpeedLimitSegment,
)
from services.contract.scenario import Scenario
from services.geometry import RoadGeometry, road_from_scenario

T0 = 1_000.0
"""Site time of the signal states, s (far from the wall clock on purpose)."""


def paper_map(scenario: Scenario, t_state: float = T0, **kw: float) -> tuple[SiteMap, Road]:
    road = road_from_scenario(scenario)
    site = SiteMap(**kw)
    site.update(road)
    for sig in scenario.signals:
        site.update(signal_state_from_plan(sig.id, road.road_id, sig.s_m, sig.plan(), t_state))
    return site, road


def state(signal_id: str = "TL1", timestamp: float | None = T0, **kw: object) -> SignalState:
    fields: dict[str, object] = {
        "signal_id": signal_id,
        "road_id": "corridor",
        "s_m": 300.0,
        "timestamp": timestamp,
        "received_at": timestamp,
        "stale": False,
        "events": [],
    }
    fields.update(kw)
    return SignalState.model_validate(fields)


def stale_ids(site: SiteMap, t_s: float) -> set[str]:
    corridor = site.corridor("corridor", t_s)
    assert corridor is not None
    return {s.signal_id for s in corridor.signals if s.stale}


def test_not_ready_until_a_road_is_known(paper_scenario: Scenario) -> None:
    site = SiteMap()
    assert not site.ready
    site.update(state())
    assert not site.ready, "a signal alone is no map"
    assert site.corridor("corridor", T0) is None
    site.update(road_from_scenario(paper_scenario))
    assert site.ready
    assert site.road("corridor") is not None
    assert site.road("elsewhere") is None


def test_newer_signal_state_replaces_older_is_ignored() -> None:
    site = SiteMap()
    site.update(state(timestamp=T0, source="first"))
    site.update(state(timestamp=T0 + 1.0, source="newer"))
    site.update(state(timestamp=T0 + 0.5, source="older"))
    assert site.signal("TL1") == state(timestamp=T0 + 1.0, source="newer")
    site.update(state(timestamp=T0 + 1.0, source="same-time"))
    assert site.signal("TL1") == state(timestamp=T0 + 1.0, source="same-time")


def test_a_state_without_spat_never_replaces_one_with_spat() -> None:
    site = SiteMap()
    site.update(state(timestamp=None, stale=True, source="placeholder"))
    site.update(state(timestamp=T0, source="spat"))
    assert site.signal("TL1") == state(timestamp=T0, source="spat")
    site.update(state(timestamp=None, stale=True, source="placeholder"))
    assert site.signal("TL1") == state(timestamp=T0, source="spat")


@given(st.lists(st.one_of(st.none(), st.floats(0.0, 1e6)), min_size=1, max_size=20))
def test_kept_state_is_the_newest_received(stamps: list[float | None]) -> None:
    """Whatever the arrival order, the kept state has the largest timestamp (None loses; on a
    tie the later arrival wins)."""
    site = SiteMap()
    for k, t in enumerate(stamps):
        site.update(state(timestamp=t, stale=t is None, source=f"m{k}"))
    kept = site.signal("TL1")
    assert kept is not None
    known = [t for t in stamps if t is not None]
    if not known:
        assert kept.source == f"m{len(stamps) - 1}"
        return
    newest = max(known)
    last = max(k for k, t in enumerate(stamps) if t == newest)
    assert kept.timestamp == newest
    assert kept.source == f"m{last}"


def test_staleness_is_judged_at_the_sample_time(paper_scenario: Scenario) -> None:
    """A signal is fresh up to `spat_timeout_s` after its SPaT, stale beyond, whatever the wall
    clock says (the states are stamped in 1970)."""
    site, _ = paper_map(paper_scenario, spat_timeout_s=3.0)
    assert stale_ids(site, T0) == set()
    assert stale_ids(site, T0 + 3.0) == set()
    assert stale_ids(site, T0 + 3.001) == {"TL1", "TL2", "TL3", "TL4"}
    assert stale_ids(site, T0 - 50.0) == set(), "a sample before the SPaT is not stale"
    # A fresh SPaT for one signal makes only that one fresh again.
    sig = paper_scenario.signals[1]
    site.update(signal_state_from_plan(sig.id, "corridor", sig.s_m, sig.plan(), T0 + 3.0))
    assert stale_ids(site, T0 + 4.0) == {"TL1", "TL3", "TL4"}


def test_default_spat_timeout(paper_scenario: Scenario) -> None:
    site, _ = paper_map(paper_scenario)
    assert site.spat_timeout_s == DEFAULT_SPAT_TIMEOUT_S
    assert stale_ids(site, T0 + DEFAULT_SPAT_TIMEOUT_S) == set()
    assert "TL1" in stale_ids(site, T0 + DEFAULT_SPAT_TIMEOUT_S + 0.01)


def test_stale_flag_or_missing_spat_is_stale_at_any_time(paper_scenario: Scenario) -> None:
    site, _ = paper_map(paper_scenario)
    tl1 = site.signal("TL1")
    assert tl1 is not None
    site.update(tl1.model_copy(update={"stale": True, "timestamp": T0 + 1.0}))
    site.update(state("TL2", timestamp=None, stale=False, s_m=650.0))  # ignored: older
    assert stale_ids(site, T0 + 1.0) == {"TL1"}
    fresh = SiteMap()
    fresh.update(road_from_scenario(paper_scenario))
    fresh.update(state("TL3", timestamp=None, stale=False, s_m=1000.0))
    assert stale_ids(fresh, T0) == {"TL1", "TL2", "TL3", "TL4"}, "no SPaT = unknown"


def test_stale_marking_does_not_change_the_stored_state(paper_scenario: Scenario) -> None:
    site, _ = paper_map(paper_scenario, spat_timeout_s=1.0)
    assert stale_ids(site, T0 + 10.0) == {"TL1", "TL2", "TL3", "TL4"}
    tl1 = site.signal("TL1")
    assert tl1 is not None and not tl1.stale
    assert stale_ids(site, T0) == set()


def test_corridor_is_cached_until_the_map_or_the_staleness_changes(
    paper_scenario: Scenario,
) -> None:
    site, _ = paper_map(paper_scenario, spat_timeout_s=2.0)
    first = site.corridor("corridor", T0)
    assert first is not None
    assert site.corridor("corridor", T0 + 1.0) is first, "same stale set: same corridor"
    stale = site.corridor("corridor", T0 + 5.0)
    assert stale is not None and stale is not first
    assert site.corridor("corridor", T0 + 6.0) is stale
    assert site.corridor("corridor", T0 + 0.5) is first, "both kept while the map is unchanged"
    site.update(
        FrictionProfile(
            road_id="corridor",
            cell_m=10.0,
            cells=[FrictionCell(from_m=100.0, mu=0.3, confidence=1.0, updated_at=T0)],
            default_mu=0.9,
        )
    )
    after = site.corridor("corridor", T0)
    assert after is not None and after is not first
    assert after.mu.min_over(0.0, 300.0) == 0.3
    assert site.corridor("corridor", T0) is after


def test_corridor_takes_only_its_own_road_signals_and_friction(paper_scenario: Scenario) -> None:
    site, road = paper_map(paper_scenario)
    other = road.model_copy(update={"road_id": "other", "signals": []})
    site.update(other)
    site.update(state("X9", road_id="other", s_m=100.0))
    site.update(FrictionProfile(road_id="other", cell_m=5.0, cells=[], default_mu=0.2))
    corridor = site.corridor("corridor", T0)
    assert corridor is not None
    assert [s.signal_id for s in corridor.signals] == ["TL1", "TL2", "TL3", "TL4"]
    assert corridor.friction is None
    assert corridor.mu.min_over(0.0, 1500.0) == 0.9
    other_corridor = site.corridor("other", T0)
    assert other_corridor is not None
    assert [s.signal_id for s in other_corridor.signals] == ["X9"]
    assert other_corridor.mu.min_over(0.0, 10.0) == 0.2


def test_matcher_follows_the_roads(paper_scenario: Scenario) -> None:
    site, road = paper_map(paper_scenario)
    geometry = RoadGeometry.from_road(road)
    lat, lon, heading = geometry.position_at(200.0)
    matcher = site.matcher()
    assert site.matcher() is matcher, "rebuilt only after a change"
    match = matcher.match(lat, lon, heading, 10.0)
    assert match is not None and match.road_id == "corridor"
    assert match.s_m == pytest.approx(200.0, abs=0.01)
    # A second road 2 km north, heading north, is matched once it arrives.
    north = Road(
        road_id="north",
        length_m=500.0,
        origin=LatLon(lat=45.521, lon=9.156),
        polyline=[(45.521, 9.156), (45.5255, 9.156)],
        speed_limit=[SpeedLimitSegment(from_m=0.0, to_m=500.0, limit_mps=13.9)],
        min_speed_mps=road.min_speed_mps,
        signals=[],
    )
    assert matcher.match(45.523, 9.156, 0.0, 10.0) is None
    site.update(north)
    on_north = site.matcher().match(45.523, 9.156, 0.0, 10.0)
    assert on_north is not None and on_north.road_id == "north"


def test_concurrent_updates_and_reads_stay_consistent(paper_scenario: Scenario) -> None:
    """Writers (Zenoh's threads) and readers (workers) at once: no error, newest state kept."""
    site, _ = paper_map(paper_scenario)
    sig = paper_scenario.signals[0]
    errors: list[BaseException] = []

    def write() -> None:
        for k in range(300):
            site.update(signal_state_from_plan(sig.id, "corridor", sig.s_m, sig.plan(), T0 + k))

    def read() -> None:
        try:
            for k in range(300):
                assert site.corridor("corridor", T0 + k) is not None
                site.matcher()
        except BaseException as exc:  # handed to the main thread
            errors.append(exc)

    threads = [threading.Thread(target=write), *(threading.Thread(target=read) for _ in range(3))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    kept = site.signal(sig.id)
    assert kept is not None and kept.timestamp == T0 + 299
