"""Energy integration against analytic cases, the regeneration limit, P = T·ω, eqs. IEC/AEC."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.contract.scenario import VehicleModel
from simulator.energy import AecMeter, EnergyModel, kwh_per_100km
from simulator.vehicle import Longitudinal, VehicleState

MODEL = VehicleModel()


def integrate(
    model: VehicleModel, v0: float, a: float, dt: float, n: int
) -> tuple[float, float, float]:
    """Battery, motor and friction-brake energy (J) of n steps at constant command a."""
    dyn, en = Longitudinal(model), EnergyModel(model)
    state = VehicleState(0.0, 0.0, v0)
    battery = motor = brakes = 0.0
    for _ in range(n):
        res = dyn.step(state, a, dt, 0.9)
        e = en.step_energy(state.v_mps, res.a_mps2, res.moving_s, dt, dyn.force_for)
        battery, motor, brakes = (
            battery + e.battery_j,
            motor + e.motor_j,
            brakes + e.friction_brake_j,
        )
        state = res.state
    return battery, motor, brakes


def test_constant_speed_energy_is_exact() -> None:
    v, t_total = 15.0, 100.0
    dyn = Longitudinal(MODEL)
    battery, motor, brakes = integrate(MODEL, v, 0.0, 0.1, 1000)
    wheel = dyn.resistance_n(v) * v
    assert motor == pytest.approx(wheel * t_total, rel=1e-12)
    assert battery == pytest.approx((wheel / 0.90 + 300.0) * t_total, rel=1e-12)
    assert brakes == 0.0
    # 1500 m at 15 m/s: (200.5 N·15/0.9 + 300 W)·100 s / 1500 m / 36 J/m = 6.75 kWh/100 km.
    assert kwh_per_100km(battery, 1500.0) == pytest.approx(
        ((0.5 * 1.225 * 2.2 * 0.3 * 225 + 147.15) * 15 / 0.9 + 300) * 100 / 1500 / 36
    )


def test_uniform_braking_regeneration_is_exact() -> None:
    """F < 0 throughout (m·b > k·v² + f): battery = aux·T + η_r·∫F·v dt, with
    ∫F·v dt = (f - m·b)·v0²/(2b) + k·v0⁴/(4b) for v = v0 - b·t."""
    v0, b = 12.0, 1.0
    dyn = Longitudinal(MODEL)
    k, f, m = dyn.k_drag, dyn.f_roll_n, MODEL.mass_kg
    n = round(v0 / b / 0.1)
    battery, motor, brakes = integrate(MODEL, v0, -b, 0.1, n)
    work = (f - m * b) * v0**2 / (2 * b) + k * v0**4 / (4 * b)
    assert motor == pytest.approx(work, rel=1e-9)
    assert battery == pytest.approx(300.0 * v0 / b + 0.65 * work, rel=1e-9)
    assert brakes == pytest.approx(0.0, abs=1e-9)


def test_regeneration_limit_sends_the_rest_to_the_friction_brakes() -> None:
    """No drag, no rolling: |P_w| = m·b·v; above v* = P_lim/(m·b) the motor takes P_lim."""
    model = VehicleModel(drag_coefficient=0.0, rolling_resistance=0.0, aux_power_w=0.0)
    v0, b, m, p_lim = 20.0, 5.0, model.mass_kg, model.regen_power_max_w
    v_star = p_lim / (m * b)  # 5.33 m/s
    absorbed = p_lim * (v0 - v_star) / b + m * v_star**2 / 2
    battery, motor, brakes = integrate(model, v0, -b, 0.1, round(v0 / b / 0.1))
    assert motor == pytest.approx(-absorbed, rel=1e-3)
    assert battery == pytest.approx(-0.65 * absorbed, rel=1e-3)
    assert brakes == pytest.approx(m * v0**2 / 2 - absorbed, rel=1e-3)


def test_standstill_costs_only_the_auxiliaries() -> None:
    battery, motor, _ = integrate(MODEL, 0.0, -1.0, 0.1, 100)
    assert battery == pytest.approx(300.0 * 10.0)
    assert motor == 0.0


def test_motor_torque_times_speed_is_motor_power() -> None:
    en = EnergyModel(MODEL)
    torque, omega = en.motor_torque_speed(1000.0, 10.0)
    assert omega == pytest.approx(10.0 / 0.31 * 9.0)
    assert torque * omega == pytest.approx(10_000.0)
    # Hard braking: the motor takes at most the regeneration limit.
    torque, omega = en.motor_torque_speed(-8000.0, 10.0)
    assert torque * omega == pytest.approx(-40_000.0)
    torque, omega = en.motor_torque_speed(500.0, 0.0)  # at standstill: torque for the force
    assert torque == pytest.approx(500.0 * 0.31 / 9.0) and omega == 0.0


def test_iec_and_aec_by_hand() -> None:
    meter = AecMeter()
    assert meter.update(5000.0, 0.0, 0.0) is None  # not moved yet: no IEC
    # 5 kW, 100 s over 1000 m: 5000·100/1000 J/m = 500 J/m = 13.89 kWh/100 km.
    assert meter.update(5000.0, 100.0, 1000.0) == pytest.approx(500.0 / 36.0)
    assert meter.update(0.0, 200.0, 1000.0) == pytest.approx(250.0 / 36.0)  # standing: IEC 0
    assert kwh_per_100km(1.0, 0.0) is None


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-50e3, 80e3), st.floats(0.1, 500.0), st.floats(0.1, 5e3)),
        min_size=1,
        max_size=40,
    )
)
def test_aec_is_the_running_mean_of_iec(samples: list[tuple[float, float, float]]) -> None:
    meter = AecMeter()
    iecs = []
    for p, t, d in samples:
        aec = meter.update(p, t, d)
        iecs.append(p * t / d / 36.0)
        assert aec == pytest.approx(float(np.mean(iecs)), rel=1e-9, abs=1e-9)
    assert not math.isnan(meter.aec or 0.0)
