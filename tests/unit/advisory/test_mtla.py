"""The non-optimal MTLA decision (flow charts MTL_FC, MTL_FC_Green, MTL_FC_Red): the paper's
situations, its road, and the choices where the paper is silent."""

import dataclasses
import math

import numpy as np
import pytest

from services.advisory.mtla import (
    Corridor,
    MtlaParams,
    MtlaResult,
    advise_mtla,
)
from services.advisory.profiles import target_speed_for_time
from services.common.signal_timing import signal_state_from_plan
from services.contract import Advisory, Reason, decode, encode
from services.contract.scenario import KMH, Scenario
from services.geometry import road_from_scenario

P = MtlaParams()


def _paper(scenario: Scenario, t_state: float = 0.0, drop: str | None = None) -> Corridor:
    road = road_from_scenario(scenario)
    states = [
        signal_state_from_plan(s.id, road.road_id, s.s_m, s.plan(), t_state)
        for s in scenario.signals
    ]
    if drop is not None:
        states = [
            s.model_copy(update={"stale": True}) if s.signal_id == drop else s for s in states
        ]
    return Corridor.from_map(road, states)


def _keep_speed_arrival(l_m: float, v: float) -> float:
    return l_m / v


# --- the paper's road ---------------------------------------------------------------------


def test_paper_road_start_is_green_to_make_the_second_light(paper_scenario: Scenario) -> None:
    r = advise_mtla(_paper(paper_scenario), 0.0, 40 * KMH, 0.0)
    assert r.active and r.reason == Reason.OK
    assert r.warning == "green"
    assert [(p.signal_id, p.green_index) for p in r.targets] == [("TL1", 1), ("TL2", 1)]
    assert r.n_green == 2
    # TL2 (650 m) is red now; its first green [18, 53) shrunk by 1.5 s is [19.5, 51.5]. The
    # slowest UAM+CSM making it by 51.5 s: eq. MUAC_i1min with l1 = 300, li = 650, t = 51.5.
    v = 40 * KMH
    b = 300 + 650 - 51.5 * v
    v_min = (b + math.sqrt(b * b + 4 * 51.5 * v * 350)) / (2 * 51.5)
    assert v_min == pytest.approx(13.0999, abs=1e-4)
    assert r.v_adm_mps == pytest.approx((v_min, 50 * KMH))
    assert r.v_ref_mps == pytest.approx(v_min + P.v_ref_inset_mps)  # closest to v, inset
    assert r.a_ref_mps2 == pytest.approx((r.v_ref_mps**2 - v * v) / 600.0)  # type: ignore[operator]
    assert 0 < r.a_ref_mps2 <= P.a_comfort_mps2  # type: ignore[operator]
    tl2 = r.targets[1]
    assert tl2.window == (19.5, 51.5)
    assert 19.5 <= tl2.arrival_s <= 51.5
    # Without advice, 40 km/h reaches TL2 at 58.5 s: red.
    assert _keep_speed_arrival(650.0, v) > 53.0


def test_efficiency_takes_the_highest_speed(paper_scenario: Scenario) -> None:
    params = MtlaParams(v_ref_choice="efficiency")
    r = advise_mtla(_paper(paper_scenario), 0.0, 40 * KMH, 0.0, params)
    assert r.warning == "green"
    assert r.v_ref_mps == pytest.approx(50 * KMH - params.v_ref_inset_mps)


# --- the three situations of "General Algorithm Overview" ----------------------------------


def test_stop_and_go_is_avoided_by_an_early_deceleration(kit) -> None:  # type: ignore[no-untyped-def]
    # Red now, green from 18 s to 58 s; 200 m ahead at 50 km/h: arrives at 14.4 s, on red.
    corridor = kit.single(200.0, green_s=40.0, red_s=40.0, offset_s=-62.0)
    v = 50 * KMH
    assert _keep_speed_arrival(200.0, v) < 18.0
    r = advise_mtla(corridor, 0.0, v, 0.0)
    assert r.warning == "red"
    assert r.reason == Reason.OK
    (target,) = r.targets
    assert target.green_index == 1 and target.window == (19.5, 56.5)
    assert 19.5 <= target.arrival_s <= 56.5
    # Highest admissible: UAM arriving at 19.5 s (eq. MUA): 2 * 200 / 19.5 - v.
    assert r.v_adm_mps == pytest.approx((20 * KMH, 400.0 / 19.5 - v))
    assert r.v_ref_mps == pytest.approx(400.0 / 19.5 - v - P.v_ref_inset_mps)
    assert r.v_ref_mps >= 20 * KMH  # type: ignore[operator]


def test_last_second_braking_becomes_an_early_gentle_one(kit) -> None:  # type: ignore[no-untyped-def]
    # Green now, ends in 5 s, then 25 s red; 400 m ahead at 50 km/h: arrives at 28.8 s, red.
    corridor = kit.single(400.0, green_s=45.0, red_s=25.0, offset_s=-40.0)
    v = 50 * KMH
    assert 5.0 < _keep_speed_arrival(400.0, v) < 30.0
    r = advise_mtla(corridor, 0.0, v, 0.0)
    assert r.warning == "red"
    (target,) = r.targets
    assert target.green_index == 2  # the next green, [30, 75) -> [31.5, 73.5]
    assert target.arrival_s >= 31.5
    assert abs(r.a_ref_mps2) < 0.5  # type: ignore[arg-type]


def test_last_second_braking_close_to_the_light_gets_a_stop_advice(kit) -> None:  # type: ignore[no-untyped-def]
    corridor = kit.single(150.0, green_s=45.0, red_s=25.0, offset_s=-40.0)
    v = 50 * KMH
    r = advise_mtla(corridor, 0.0, v, 0.0)
    assert r.warning == "red" and r.reason == Reason.NO_FEASIBLE
    assert r.v_ref_mps == 0.0 and r.targets == () and r.n_green == 0
    # uniform deceleration halting stop_gap_m (1 m) before the line: v^2 / (2 * 149)
    assert r.a_ref_mps2 == pytest.approx(-v * v / (2 * 149.0))
    assert abs(r.a_ref_mps2) < P.d_comfort_mps2  # type: ignore[arg-type]


def test_unnecessary_stop_is_avoided_by_speeding_up(kit) -> None:  # type: ignore[no-untyped-def]
    # Green now, ends in 14 s; 200 m ahead at 50 km/h (limit 70): arrives at 14.4 s, red.
    corridor = kit.single(200.0, green_s=30.0, red_s=30.0, offset_s=-16.0, limit_kmh=70.0)
    v = 50 * KMH
    assert _keep_speed_arrival(200.0, v) > 14.0
    r = advise_mtla(corridor, 0.0, v, 0.0)
    assert r.warning == "green"
    (target,) = r.targets
    assert target.green_index == 1 and target.arrival_s <= 12.5
    v_lo = 400.0 / 12.5 - v  # UAM arriving at the shrunk end, eq. MUA
    assert r.v_adm_mps == pytest.approx((v_lo, 70 * KMH))
    assert v_lo < r.v_ref_mps <= 70 * KMH  # type: ignore[operator]


# --- Activation Check ------------------------------------------------------------------


def test_activation_horizon_and_latch(kit) -> None:  # type: ignore[no-untyped-def]
    plan = kit.plan(60.0, 0.0, [("green", 30.0), ("red", 30.0)])
    corridor = kit.corridor([("A", 300.0, plan), ("B", 1200.0, plan)])
    v = 40 * KMH
    far = advise_mtla(corridor, -250.0, v, 0.0)  # 550 m before A
    assert not far.active and far.reason == Reason.INACTIVE and far.warning == "none"
    near = advise_mtla(corridor, -150.0, v, 0.0)
    assert near.active
    # Past A, B is 800 m away: active only because the previous result was (latch).
    assert not advise_mtla(corridor, 400.0, v, 60.0).active
    latched = advise_mtla(corridor, 400.0, v, 60.0, previous=near)
    assert latched.active and latched.warning == "none"
    # 40 km/h reaches B at 132 s, in its next green [120, 150): j = 2
    assert [(p.signal_id, p.green_index) for p in latched.targets] == [("B", 2)]
    past = advise_mtla(corridor, 1250.0, v, 140.0, previous=latched)
    assert not past.active and past.reason == Reason.INACTIVE


def test_no_signals_at_all(kit) -> None:  # type: ignore[no-untyped-def]
    r = advise_mtla(kit.corridor([]), 0.0, 10.0, 0.0)
    assert not r.active and r.reason == Reason.NO_SIGNAL_DATA and r.v_ref_mps is None


# --- stale or unknown SPaT (issue (e)) -----------------------------------------------------


def test_stale_first_light_gives_no_advice(paper_scenario: Scenario) -> None:
    r = advise_mtla(_paper(paper_scenario, drop="TL1"), 0.0, 40 * KMH, 0.0)
    assert r.active and r.warning == "none" and r.reason == Reason.STALE_SPAT
    assert r.v_ref_mps is None and r.a_ref_mps2 is None and r.targets == ()


def test_stale_second_light_stops_the_plan_before_it(paper_scenario: Scenario) -> None:
    r = advise_mtla(_paper(paper_scenario, drop="TL2"), 0.0, 40 * KMH, 0.0)
    assert r.reason == Reason.OK
    assert [p.signal_id for p in r.targets] == ["TL1"]
    assert r.warning == "none"  # 40 km/h makes TL1's green


def test_missing_signal_state_is_unknown(kit) -> None:  # type: ignore[no-untyped-def]
    road = kit.road(signals=[("TL1", 300.0)])
    r = advise_mtla(Corridor.from_map(road, []), 0.0, 10.0, 0.0)
    assert r.reason == Reason.STALE_SPAT and r.warning == "none"


def test_expired_events_are_unknown(kit) -> None:  # type: ignore[no-untyped-def]
    corridor = kit.single(300.0, green_s=30.0, red_s=30.0, t_state=0.0)
    # The state lists six phase boundaries from t = 0 (180 s); at t = 500 it says nothing.
    r = advise_mtla(corridor, 0.0, 10.0, 500.0)
    assert r.reason == Reason.STALE_SPAT


# --- the first light impossible (issue (c)) and the committed vehicle ----------------------


def test_stop_advice_never_asks_more_than_friction(kit) -> None:  # type: ignore[no-untyped-def]
    corridor = kit.single(30.0, green_s=30.0, red_s=30.0, offset_s=-40.0)  # red for 10 s more
    v = 50 * KMH
    dry = advise_mtla(corridor, 0.0, v, 0.0)
    assert dry.reason == Reason.NO_FEASIBLE and dry.warning == "red" and dry.v_ref_mps == 0.0
    need = v * v / (2 * 29.0)
    assert need > P.d_comfort_mps2
    assert dry.a_ref_mps2 == pytest.approx(-need)  # above comfort, but within 0.5 * 0.9 * g
    icy = Corridor.from_map(corridor.road, corridor.signals, kit.friction([], default=0.3))
    r = advise_mtla(icy, 0.0, v, 0.0)
    assert r.a_ref_mps2 == pytest.approx(-P.friction_safety * 0.3 * 9.81)


def test_committed_vehicle_is_not_told_to_brake_hard(kit) -> None:  # type: ignore[no-untyped-def]
    # Green ends in 2.5 s; 25 m ahead at 50 km/h it clears the line at 1.8 s (inside the raw
    # green, not the shrunk one); stopping would need 4 m/s^2 > comfort.
    corridor = kit.single(25.0, green_s=30.0, red_s=30.0, offset_s=-27.5)
    v = 50 * KMH
    r = advise_mtla(corridor, 0.0, v, 0.0)
    assert r.warning == "none" and r.reason == Reason.OK
    assert r.v_ref_mps == v and r.a_ref_mps2 == 0.0 and r.targets == ()


def test_late_vehicle_that_would_arrive_on_red_is_told_to_stop(kit) -> None:  # type: ignore[no-untyped-def]
    # Same light, 45 m ahead at 60 km/h: it would reach the line at 2.7 s, after the switch.
    corridor = kit.single(45.0, green_s=30.0, red_s=30.0, offset_s=-27.5, limit_kmh=70.0)
    v = 60 * KMH
    r = advise_mtla(corridor, 0.0, v, 0.0)
    assert r.warning == "red" and r.reason == Reason.NO_FEASIBLE
    assert r.a_ref_mps2 == pytest.approx(-v * v / (2 * 44.0))


def test_standing_at_the_stop_line_on_green_is_told_to_go(kit) -> None:  # type: ignore[no-untyped-def]
    corridor = kit.single(300.0, green_s=40.0, red_s=35.0, offset_s=-5.0)
    r = advise_mtla(corridor, 299.5, 0.0, 0.0)
    assert r.warning == "green" and r.targets[0].signal_id == "TL1"
    assert 0.0 < r.v_ref_mps <= math.sqrt(2 * 0.9 * P.a_comfort_mps2 * 0.5) + 1e-9  # type: ignore[operator]


# --- AMC: friction and speed limits ------------------------------------------------------


def test_low_friction_turns_a_speed_up_into_a_stop(kit) -> None:  # type: ignore[no-untyped-def]
    # 100 m ahead at 30 km/h, green ends in 9.6 s: needs about 1 m/s^2.
    corridor = kit.single(100.0, green_s=30.0, red_s=40.0, offset_s=-20.4, limit_kmh=70.0)
    v = 30 * KMH
    dry = advise_mtla(corridor, 0.0, v, 0.0)
    assert dry.warning == "green"
    assert 0.9 < dry.a_ref_mps2 < 1.2  # type: ignore[operator]
    wet = Corridor.from_map(corridor.road, corridor.signals, kit.friction([(0.0, 0.2)], 50.0))
    r = advise_mtla(wet, 0.0, v, 0.0)  # 0.5 * 0.2 * g = 0.98 m/s^2, 90 % for a new plan
    assert r.warning == "red" and r.reason == Reason.NO_FEASIBLE
    assert abs(r.a_ref_mps2) <= 0.5 * 0.2 * 9.81 + 1e-12  # type: ignore[arg-type]


def test_lowest_limit_over_the_manoeuvre_caps_v_adm(kit) -> None:  # type: ignore[no-untyped-def]
    always = kit.plan(60.0, 0.0, [("green", 60.0)])
    segments = [(0.0, 400.0, 50.0), (400.0, 700.0, 30.0), (700.0, 1500.0, 50.0)]
    corridor = kit.corridor([("A", 300.0, always), ("B", 650.0, always)], segments=segments)
    r = advise_mtla(corridor, 0.0, 40 * KMH, 0.0)
    assert [p.signal_id for p in r.targets] == ["A", "B"]
    assert r.v_adm_mps[1] == pytest.approx(30 * KMH)  # type: ignore[index]
    assert r.warning == "red" and r.v_ref_mps <= 30 * KMH  # type: ignore[operator]


# --- output --------------------------------------------------------------------------------


def test_reference_profile_is_uam_then_csm(paper_scenario: Scenario) -> None:
    r = advise_mtla(_paper(paper_scenario), 0.0, 40 * KMH, 0.0)
    v_ref, a_ref = r.v_ref_mps, r.a_ref_mps2
    assert v_ref is not None and a_ref is not None
    v, a = r.reference(horizon_s=60.0, dt_s=0.1)
    assert v.shape == a.shape == (601,)
    t = np.arange(601) * 0.1
    t_switch = (v_ref - r.v_mps) / a_ref  # = 2 l1 / (v + v_ref), the UAM to TL1
    assert t_switch == pytest.approx(600.0 / (r.v_mps + v_ref))
    before = t < t_switch
    assert np.allclose(v[before], r.v_mps + a_ref * t[before])
    assert np.allclose(a[before], a_ref) and np.allclose(a[~before], 0.0)
    assert np.allclose(v[~before], v_ref)


def test_reference_of_stop_and_of_no_advice(kit) -> None:  # type: ignore[no-untyped-def]
    stop = advise_mtla(kit.single(150.0, 45.0, 25.0, offset_s=-40.0), 0.0, 50 * KMH, 0.0)
    v, a = stop.reference(30.0, 0.5)
    assert v[0] == pytest.approx(50 * KMH) and v[-1] == 0.0 and np.all(np.diff(v) <= 0)
    assert a[0] == stop.a_ref_mps2 and a[-1] == 0.0
    none = advise_mtla(kit.single(900.0, 45.0, 25.0), 0.0, 12.0, 0.0)
    v, a = none.reference(5.0, 1.0)
    assert np.all(v == 12.0) and np.all(a == 0.0) and len(v) == 6
    with pytest.raises(ValueError, match="dt_s"):
        none.reference(5.0, 0.0)


def test_to_advisory_round_trips_through_the_codec(paper_scenario: Scenario) -> None:
    r = advise_mtla(_paper(paper_scenario), 0.0, 40 * KMH, 0.0)
    adv = r.to_advisory("ego", sample_timestamp=0.0, compute_ms=0.05, road_id="corridor")
    payload, encoding = encode(adv)
    back = decode(Advisory, payload, encoding)
    assert back == adv
    assert back.warning == "green" and back.mode == "mtla" and back.n_green == 2
    assert [t.signal_id for t in back.targets] == ["TL1", "TL2"]
    assert back.v_adm_mps == r.v_adm_mps
    inactive = MtlaResult(False, "none", "inactive", None, None, None, (), 0, 1.0, 2.0, 3.0)
    assert inactive.to_advisory("ego", 1.0, 0.0).reason == "inactive"


def test_invalid_state_and_params_raise(paper_scenario: Scenario) -> None:
    corridor = _paper(paper_scenario)
    for s, v, t in ((math.nan, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 1.0, math.inf)):
        with pytest.raises(ValueError, match="state must be finite"):
            advise_mtla(corridor, s, v, t)
    with pytest.raises(ValueError, match="time_margin_s"):
        MtlaParams(time_margin_s=-1.0)
    with pytest.raises(ValueError, match="entry_factor"):
        MtlaParams(entry_factor=0.0)
    with pytest.raises(ValueError, match="v_ref_choice"):
        MtlaParams(v_ref_choice="fastest")  # type: ignore[arg-type]
    assert dataclasses.replace(P, time_margin_s=0.0).time_margin_s == 0.0


def test_first_light_window_uses_mua_and_later_ones_muac(paper_scenario: Scenario) -> None:
    """The admissible bounds come from the closed forms: UAM for TL1, UAM+CSM for TL2."""
    r = advise_mtla(_paper(paper_scenario), 100.0, 45 * KMH, 5.0)
    v = 45 * KMH
    lo_tl1 = target_speed_for_time(200.0, 200.0, v, 38.5 - 5.0)
    lo_tl2 = target_speed_for_time(200.0, 550.0, v, 51.5 - 5.0)
    assert [p.signal_id for p in r.targets] == ["TL1", "TL2"]
    assert r.v_adm_mps is not None
    assert lo_tl1 < lo_tl2
    assert r.v_adm_mps[0] == pytest.approx(lo_tl2)
    assert r.warning == "none"  # 45 km/h makes both
