"""Closed forms of the non-optimal MTLA (eqs. MUA, MUAC_eq, MUAC_i1min) against numbers
worked by hand, term by term."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.advisory.profiles import (
    arrival_time,
    reachable_speeds,
    stopping_deceleration,
    target_speed_for_time,
    uam_csm_for_speed,
    uam_csm_for_time,
    uam_for_speed,
    uam_for_time,
)


def test_mua_given_time_by_hand() -> None:
    # l1 = 100 m, v = 10 m/s, t = 8 s:
    # a = 2 (l1 - v t) / t^2 = 2 (100 - 80) / 64 = 0.625; v_target = v + a t = 10 + 5 = 15.
    m = uam_for_time(100.0, 10.0, 8.0)
    assert m.a_mps2 == pytest.approx(0.625)
    assert m.v_target_mps == pytest.approx(15.0)
    assert m.t_accel_s == m.t_total_s == 8.0
    assert not m.stops
    # d = v t + a t^2 / 2 = 80 + 20 = 100 (the first equation of MUA holds).
    assert 10.0 * 8.0 + 0.5 * m.a_mps2 * 64.0 == pytest.approx(100.0)


def test_mua_given_time_too_late_stops_at_the_line() -> None:
    # 2 l1 / t - v = 200 / 30 - 10 < 0: the UAM would reverse. Latest UAM arrival: a stop at
    # the line after 2 l1 / v = 20 s with a = -v^2 / (2 l1) = -0.5.
    m = uam_for_time(100.0, 10.0, 30.0)
    assert m.stops
    assert m.v_target_mps == 0.0
    assert m.a_mps2 == pytest.approx(-0.5)
    assert m.t_total_s == pytest.approx(20.0)


def test_mua_given_speed_by_hand() -> None:
    # t = 2 l1 / (v + v_t) = 200 / 25 = 8; a = (v_t^2 - v^2) / (2 l1) = (225 - 100) / 200.
    m = uam_for_speed(100.0, 10.0, 15.0)
    assert m.t_total_s == pytest.approx(8.0)
    assert m.a_mps2 == pytest.approx(0.625)


def test_mua_standing_still_never_arrives() -> None:
    m = uam_for_speed(50.0, 0.0, 0.0)
    assert m.t_total_s == math.inf
    assert m.a_mps2 == 0.0


def test_muac_i1min_by_hand() -> None:
    # l1 = 100, li = 300, v = 10, t_ig1 = 25:
    # li + l1 - t v = 400 - 250 = 150
    # (-li - l1 + t v)^2 = (-150)^2 = 22 500;  4 t v (li - l1) = 4 * 25 * 10 * 200 = 200 000
    # sqrt(222 500) = 471.699 057;  v_min = (150 + 471.699 057) / 50 = 12.433 981
    # t_1min = t - (li - l1) / v_min = 25 - 200 / 12.433 981 = 25 - 16.084 953 = 8.915 047
    # a_min = 2 l1 / t1^2 - 2 v / t1 = 200 / 79.478 066 - 20 / 8.915 047 = 2.516 418 - 2.243 398
    m = uam_csm_for_time(100.0, 300.0, 10.0, 25.0)
    assert m.v_target_mps == pytest.approx(12.433981, abs=1e-5)
    assert m.t_accel_s == pytest.approx(8.915047, abs=1e-5)
    assert m.a_mps2 == pytest.approx(2.516418 - 2.243398, abs=1e-5)
    assert m.t_total_s == 25.0
    # MUAC_eq holds: d1 = v t1 + a t1^2 / 2 = l1, v_t = v + a t1, d2 = v_t t2 = li - l1.
    t1, a, vt = m.t_accel_s, m.a_mps2, m.v_target_mps
    assert 10.0 * t1 + 0.5 * a * t1 * t1 == pytest.approx(100.0)
    assert 10.0 + a * t1 == pytest.approx(vt)
    assert vt * (25.0 - t1) == pytest.approx(200.0)


def test_muac_i1min_when_t_v_exceeds_l1_plus_li() -> None:
    # l1 = 100, li = 300, v = 15, t = 40: t v - l1 - li = 200 > 0 (the cancellation branch).
    # paper form: (400 - 600 + sqrt(200^2 + 4 * 40 * 15 * 200)) / 80 = (-200 + 721.110 255) / 80
    m = uam_csm_for_time(100.0, 300.0, 15.0, 40.0)
    assert m.v_target_mps == pytest.approx(521.110255 / 80.0, abs=1e-6)
    assert m.a_mps2 < 0.0


def test_muac_from_standstill() -> None:
    # v = 0: v_t = (l1 + li) / t = 400 / 40 = 10; t1 = 2 l1 / v_t = 20; a = v_t / t1 = 0.5.
    m = uam_csm_for_time(100.0, 300.0, 0.0, 40.0)
    assert m.v_target_mps == pytest.approx(10.0)
    assert m.t_accel_s == pytest.approx(20.0)
    assert m.a_mps2 == pytest.approx(0.5)


def test_muac_with_li_equal_l1_is_mua() -> None:
    assert uam_csm_for_time(100.0, 100.0, 10.0, 8.0) == uam_for_time(100.0, 10.0, 8.0)
    assert uam_csm_for_speed(100.0, 100.0, 10.0, 15.0) == uam_for_speed(100.0, 10.0, 15.0)


def test_muac_given_speed_by_hand() -> None:
    # t1 = 2 l1 / (v + v_t) = 8; t2 = (li - l1) / v_t = 200 / 15; a = 0.625.
    m = uam_csm_for_speed(100.0, 300.0, 10.0, 15.0)
    assert m.t_accel_s == pytest.approx(8.0)
    assert m.t_total_s == pytest.approx(8.0 + 200.0 / 15.0)
    assert m.a_mps2 == pytest.approx(0.625)
    back = uam_csm_for_time(100.0, 300.0, 10.0, m.t_total_s)
    assert back.v_target_mps == pytest.approx(15.0)


def test_muac_infinite_time_and_zero_speed() -> None:
    assert target_speed_for_time(100.0, 300.0, 10.0, math.inf) == 0.0
    assert uam_csm_for_speed(100.0, 300.0, 10.0, 0.0).t_total_s == math.inf
    assert arrival_time(100.0, 300.0, 0.0, 0.0) == math.inf


def test_stopping_and_reachable_by_hand() -> None:
    assert stopping_deceleration(50.0, 10.0) == pytest.approx(1.0)
    # l1 = 10, v = 10, up 2, down 2.5: [sqrt(100 - 50), sqrt(100 + 40)]
    lo, hi = reachable_speeds(10.0, 10.0, 2.0, 2.5)
    assert lo == pytest.approx(math.sqrt(50.0))
    assert hi == pytest.approx(math.sqrt(140.0))
    assert reachable_speeds(100.0, 10.0, 2.0, 2.5)[0] == 0.0


@pytest.mark.parametrize(
    "call",
    [
        lambda: uam_for_time(0.0, 10.0, 5.0),
        lambda: uam_for_time(100.0, -1.0, 5.0),
        lambda: uam_for_time(100.0, 10.0, 0.0),
        lambda: uam_for_time(100.0, 10.0, math.nan),
        lambda: uam_csm_for_time(100.0, 50.0, 10.0, 5.0),
        lambda: uam_csm_for_speed(100.0, 300.0, 10.0, -2.0),
        lambda: uam_for_speed(math.inf, 10.0, 5.0),
        lambda: stopping_deceleration(0.0, 5.0),
    ],
)
def test_invalid_arguments_raise(call: object) -> None:
    with pytest.raises(ValueError, match="must be"):
        call()  # type: ignore[operator]


@given(
    l1=st.floats(1.0, 500.0),
    extra=st.one_of(st.just(0.0), st.floats(1.0, 800.0)),
    v=st.floats(0.0, 25.0),
    t=st.floats(0.5, 300.0),
)
def test_target_speed_for_time_round_trips(l1: float, extra: float, v: float, t: float) -> None:
    """Eq. MUAC_i1min inverts MUAC_eq: the profile with that target speed arrives at t."""
    li = l1 + extra
    vt = target_speed_for_time(l1, li, v, t)
    assert vt >= 0.0
    if vt > 0.0:
        assert arrival_time(l1, li, v, vt) == pytest.approx(t, rel=1e-9, abs=1e-9)
        m = uam_csm_for_time(l1, li, v, t)
        assert m.v_target_mps == pytest.approx(vt)
        assert m.a_mps2 == pytest.approx((vt * vt - v * v) / (2.0 * l1), rel=1e-6, abs=1e-9)
    else:  # only the first light can need a stop: even v_t = 0 arrives by t
        assert extra == 0.0
        assert 2.0 * l1 / v <= t + 1e-9
