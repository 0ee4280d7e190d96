"""Kinematic reach of the NMPC's model: witnesses, closed forms, the acceleration projection."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.advisory.nmpc_reach import (
    Limits,
    go_witness,
    integrate,
    max_progress_m,
    min_progress_m,
    project_accel,
    recoverable_min_accel,
    stop_distance_m,
    stop_witness,
)

LIM = Limits(j_min=-2.0, j_max=2.0, a_lo=-6.0, a_hi=2.5)
DT = 0.1


def simulate(v0: float, a0: float, jerk: float, t: float, steps: int = 20_000) -> float:
    """Distance under a constant jerk by fine explicit integration (independent check)."""
    h = t / steps
    s, v, a = 0.0, v0, a0
    for _ in range(steps):
        s += v * h + a * h * h / 2 + jerk * h**3 / 6
        v += a * h + jerk * h * h / 2
        a += jerk * h
    return s


def test_stop_distance_of_the_symmetric_triangle() -> None:
    # From 13.9 m/s at a = 0 with |j| = 2: peak sqrt(13.9 * 2) and T = 2 * peak / 2; the
    # speed is point-symmetric about T/2, so the distance is v0 * T / 2.
    peak = math.sqrt(13.9 * 2.0)
    assert stop_distance_m(13.9, 0.0, LIM) == pytest.approx(13.9 * peak / 2.0, rel=1e-9)


def test_stop_distance_with_a_hold_at_the_deceleration_limit() -> None:
    lim = Limits(j_min=-2.0, j_max=2.0, a_lo=-2.0, a_hi=2.5)
    # ramp 1 s to -2 (dv -1), hold, ramp 1 s back (dv -1): hold takes (20 - 2) / 2 = 9 s
    d = simulate(20.0, 0.0, -2.0, 1.0)
    v1 = 19.0
    d += v1 * 9.0 - 2.0 * 81.0 / 2
    d += simulate(1.0, -2.0, 2.0, 1.0)
    assert stop_distance_m(20.0, 0.0, lim) == pytest.approx(d, rel=1e-6)


def test_min_progress_follows_the_stop_then_stands_still() -> None:
    d = stop_distance_m(10.0, 0.5, LIM)
    assert min_progress_m(10.0, 0.5, 100.0, LIM) == pytest.approx(d)
    assert min_progress_m(10.0, 0.5, 1.0, LIM) == pytest.approx(simulate(10.0, 0.5, -2.0, 1.0))
    assert min_progress_m(10.0, 0.5, 0.0, LIM) == 0.0


def test_max_progress_ramps_to_a_hi_then_holds_it() -> None:
    # 1.25 s to go from 0 to 2.5 m/s2 at 2 m/s3, then 2.75 s at 2.5
    d1 = simulate(5.0, 0.0, 2.0, 1.25)
    v1 = 5.0 + 2.0 * 1.25**2 / 2
    expected = d1 + v1 * 2.75 + 2.5 * 2.75**2 / 2
    assert max_progress_m(5.0, 0.0, 4.0, LIM) == pytest.approx(expected, rel=1e-6)
    assert max_progress_m(5.0, 0.0, -1.0, LIM) == 0.0


def test_integrate_is_exact_for_a_piecewise_constant_jerk() -> None:
    jerk = np.array([1.0, -2.0, 0.5])
    w = integrate(3.0, 0.2, jerk, 0.5)
    s, v, a = 0.0, 3.0, 0.2
    for k, j in enumerate(jerk):
        s += simulate(v, a, j, 0.5)
        v += a * 0.5 + j * 0.125
        a += j * 0.5
        assert (w.s[k + 1], w.v[k + 1], w.a[k + 1]) == pytest.approx((s, v, a), rel=1e-6)


def test_recoverable_acceleration_is_zero_at_rest_and_keeps_v_nonnegative() -> None:
    assert recoverable_min_accel(0.0, 2.0, DT) == 0.0
    a0 = recoverable_min_accel(3.0, 2.0, DT)
    n = math.ceil(-a0 / (2.0 * DT) - 1e-12)
    assert 3.0 + a0 * n * DT / 2 >= -1e-12


def test_limits_are_validated() -> None:
    with pytest.raises(ValueError, match="j_min"):
        Limits(1.0, 2.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="a_lo"):
        Limits(-1.0, 2.0, 0.5, 1.0)
    with pytest.raises(ValueError, match="v0"):
        stop_distance_m(-1.0, 0.0, LIM)


def test_a_stop_witness_from_rest() -> None:
    w = stop_witness(0.0, 0.0, LIM, DT, 60)
    assert w is not None and np.all(w.s == 0.0) and np.all(w.v == 0.0)


@settings(max_examples=300, deadline=None)
@given(v0=st.floats(0.0, 25.0), a0=st.floats(-8.0, 3.0))
def test_witnesses_respect_every_limit_from_any_projected_state(v0: float, a0: float) -> None:
    """From a projected state both witnesses exist and satisfy the OCP's limits; the stop is
    never shorter than the continuous optimum and not much longer; progress never beats it."""
    a0 = project_accel(a0, v0, LIM, DT)
    stop = stop_witness(v0, a0, LIM, DT, 600)
    assert stop is not None
    go = go_witness(v0, a0, LIM, DT, 60)
    for w in (stop, go):
        assert np.all(w.j >= LIM.j_min - 1e-9) and np.all(w.j <= LIM.j_max + 1e-9)
        assert np.all(w.a[1:] >= LIM.a_lo - 1e-9) and np.all(w.a[1:] <= LIM.a_hi + 1e-9)
        assert np.all(w.v >= 0.0)
    assert stop.v[-1] == pytest.approx(0.0, abs=1e-9)
    assert stop.a[-1] == pytest.approx(0.0, abs=1e-9)
    continuous = stop_distance_m(v0, a0, LIM)
    slack = 2.0 * DT * (v0 + abs(a0) * 1.0) + 0.05  # rounding each phase up to whole steps
    assert continuous - 1e-6 <= stop.s[-1] <= continuous + slack
    assert go.s[-1] <= max_progress_m(v0, a0, 6.0, LIM) + 1e-6
