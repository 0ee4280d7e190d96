"""The 1-DOF vehicle model against hand numbers: force balance, coast-down, braking distance,
force and tyre limits, no rolling backwards."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.contract.scenario import VehicleModel
from simulator.vehicle import G_MPS2, Longitudinal, VehicleState, stopping_distance_m

MODEL = VehicleModel()  # 1500 kg, A_f 2.2 m², C_d 0.30, C_r 0.010, ρ 1.225


def test_steady_speed_force_balance_by_hand() -> None:
    dyn = Longitudinal(MODEL)
    v = 20.0
    # ½·1.225·2.2·0.30·20² = 161.70 N of drag, 1500·9.81·0.010 = 147.15 N of rolling resistance.
    assert dyn.steady_force_n(v) == pytest.approx(161.70 + 147.15, abs=1e-9)
    res = dyn.step(VehicleState(0.0, 100.0, v), 0.0, 0.1, 0.9)
    assert res.force_n == pytest.approx(308.85, abs=1e-9)
    assert res.state.v_mps == v
    assert res.state.s_m == pytest.approx(102.0, abs=1e-12)


def test_coast_down_matches_the_analytic_solution() -> None:
    """F = 0: m·dv/dt = -(k·v² + f), v(t) = √(f/k)·tan(atan(v0·√(k/f)) - √(k·f)/m·t)."""
    dyn = Longitudinal(MODEL)
    k, f, m = dyn.k_drag, dyn.f_roll_n, MODEL.mass_kg
    v0, dt = 25.0, 0.1
    state = VehicleState(0.0, 0.0, v0)
    t_end = 60.0
    for _ in range(round(t_end / dt)):
        res = dyn.step(state, -dyn.resistance_n(state.v_mps) / m, dt, 0.9)
        assert res.force_n == pytest.approx(0.0, abs=1e-9)
        state = res.state
    exact = math.sqrt(f / k) * math.tan(
        math.atan(v0 * math.sqrt(k / f)) - math.sqrt(k * f) / m * t_end
    )
    # 25 m/s (0.267 m/s² of resistance) coasts down to about 13.3 m/s in a minute; holding a
    # over a step is first order in dt.
    assert 13.0 < exact < 13.7
    assert state.v_mps == pytest.approx(exact, rel=2e-3)


def test_braking_distance_and_exact_stop() -> None:
    dyn = Longitudinal(MODEL)
    v0, b = 50.0 / 3.6, 2.5
    state = VehicleState(0.0, 0.0, v0)
    steps = 0
    while state.v_mps > 0.0:
        res = dyn.step(state, -b, 0.1, 0.9)
        assert res.state.v_mps >= 0.0
        state = res.state
        steps += 1
    # (50/3.6)² / (2·2.5) = 38.58 m, reached after 5.56 s: exactly, not a step later.
    assert state.s_m == pytest.approx(stopping_distance_m(v0, b), abs=1e-9)
    assert state.s_m == pytest.approx(38.58, abs=0.01)
    assert steps == math.ceil(v0 / b / 0.1)
    # At rest a braking command keeps it there, with no force.
    res = dyn.step(state, -b, 0.1, 0.9)
    assert res.state.v_mps == 0.0 and res.state.s_m == state.s_m and res.force_n == 0.0


def test_acceleration_force_and_tyre_limits() -> None:
    dyn = Longitudinal(MODEL)
    # a_max (2.5 m/s²) at low speed.
    res = dyn.step(VehicleState(0.0, 0.0, 5.0), 10.0, 0.1, 0.9)
    assert res.a_mps2 == pytest.approx(MODEL.a_max_mps2) and res.accel_limited
    # F_max (4500 N) at 40 m/s: 2.5 m/s² needs 3750 + 0.40425·1600 + 147.15 = 4543.95 N, so
    # a = (4500 - 793.95) / 1500 = 2.4707 m/s².
    res = dyn.step(VehicleState(0.0, 0.0, 40.0), 2.5, 0.1, 0.9)
    assert res.requested_force_n == pytest.approx(4543.95)
    assert res.force_n == pytest.approx(MODEL.f_max_n) and res.force_limited
    assert res.a_mps2 == pytest.approx(2.4707, abs=1e-4)
    # F_min (-9000 N) on dry asphalt.
    res = dyn.step(VehicleState(0.0, 0.0, 15.0), -20.0, 0.1, 0.9)
    assert res.force_n == pytest.approx(MODEL.f_min_n) and res.force_limited
    # On μ 0.3 the tyre limits braking to μ·m·g = 4414.5 N.
    res = dyn.step(VehicleState(0.0, 0.0, 15.0), -6.0, 0.1, 0.3)
    assert res.force_n == pytest.approx(-0.3 * 1500.0 * G_MPS2)
    assert res.friction_limited and not res.force_limited
    assert res.requested_force_n == pytest.approx(dyn.force_for(-6.0, 15.0))


def test_no_grip_no_motion_from_rest() -> None:
    dyn = Longitudinal(MODEL)
    res = dyn.step(VehicleState(0.0, 3.0, 0.0), 1.0, 0.1, 0.0)
    assert res.state.v_mps == 0.0 and res.state.s_m == 3.0
    with pytest.raises(ValueError, match="finite"):
        dyn.step(VehicleState(0.0, 0.0, 1.0), math.nan, 0.1, 0.9)


@settings(max_examples=200, deadline=None)
@given(
    v=st.floats(0.0, 40.0),
    a=st.floats(-50.0, 50.0),
    mu=st.floats(0.05, 1.5),
    dt=st.floats(0.01, 1.0),
)
def test_step_invariants(v: float, a: float, mu: float, dt: float) -> None:
    dyn = Longitudinal(MODEL)
    res = dyn.step(VehicleState(1.0, 10.0, v), a, dt, mu)
    grip = mu * MODEL.mass_kg * G_MPS2
    assert res.state.v_mps >= 0.0
    assert res.state.s_m >= 10.0
    assert res.state.t_s == pytest.approx(1.0 + dt)
    assert -grip - 1e-6 <= res.force_n <= grip + 1e-6
    assert MODEL.f_min_n - 1e-6 <= res.force_n <= MODEL.f_max_n + 1e-6
    assert res.a_mps2 <= MODEL.a_max_mps2 + 1e-12
    assert 0.0 <= res.moving_s <= dt
