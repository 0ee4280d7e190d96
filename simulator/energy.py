"""Battery energy of an EV from the tyre force, and the paper's energy figures (eqs. IEC, AEC).

Power flow (defaults in `VehicleModel`; the paper gives none, it reads P = T·ω in CarMaker):
- wheel power P_w = F·v (F the tyre force of the 1-DOF model, v the speed);
- traction (P_w >= 0): the motor delivers P_w, the battery supplies P_w / η_traction
  (η_traction lumps inverter, motor and gear losses; default 0.90);
- braking (P_w < 0): the motor absorbs up to `regen_power_max_w` of mechanical power and returns
  η_regen of it to the battery (default 0.65 up to 40 kW); the friction brakes take the rest;
- the auxiliary load (default 300 W) is drawn all the time, moving or not.

So P_battery = P_w / η_t + P_aux when P_w >= 0, and -η_r·min(-P_w, P_regen,max) + P_aux when
braking. The motor shaft power is P_motor = T·ω = P_w in traction and -min(-P_w, P_regen,max) in
regeneration; ω = v / r_wheel · gear_ratio and T = P_motor / ω (at ω = 0: T = F·r / gear, 0 W).

Energy over a control step is integrated exactly in time for the model's constant acceleration
within the step (the wheel power is then a cubic polynomial of time): composite Simpson's rule
on five points over the moving part of the step; it is exact unless the power changes regime
(traction/regeneration, regeneration limit) inside the step, and then accurate to O(dt³).

I.E.C. (eq. IEC) = P·(travelled time)/(travelled distance) with P = T·ω; A.E.C. (eq. AEC) is the
running mean of the I.E.C. over the samples. Both in kWh/100 km (1 kWh/100 km = 36 J/m). The IEC
is undefined before the vehicle has moved; the AEC averages the samples from the first one with
a travelled distance > 0.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

from services.contract.scenario import VehicleModel

J_PER_M_PER_KWH_100KM = 3.6e6 / 1e5
"""1 kWh/100 km expressed in J/m (= 36)."""


def kwh_per_100km(energy_j: float, distance_m: float) -> float | None:
    """Energy per distance in kWh/100 km, None if no distance was driven."""
    if distance_m <= 0.0:
        return None
    return energy_j / distance_m / J_PER_M_PER_KWH_100KM


@dataclass(frozen=True)
class PowerSplit:
    """Instantaneous powers, W: wheel (F·v), motor shaft (T·ω), battery, friction brakes."""

    wheel_w: float
    motor_w: float
    battery_w: float
    friction_brake_w: float


@dataclass(frozen=True)
class StepEnergy:
    """Energies over one step, J: battery (incl. auxiliaries), motor shaft, friction brakes."""

    battery_j: float
    motor_j: float
    friction_brake_j: float


class EnergyModel:
    """Battery, motor and brake power from the wheel power (see the module docstring)."""

    def __init__(self, model: VehicleModel) -> None:
        self.eta_t = model.traction_efficiency
        self.eta_r = model.regen_efficiency
        self.p_regen_max = model.regen_power_max_w
        self.p_aux = model.aux_power_w
        self.wheel_radius_m = model.wheel_radius_m
        self.gear_ratio = model.gear_ratio

    def split(self, wheel_w: float) -> PowerSplit:
        """How wheel power `wheel_w` (W) splits into motor, battery and friction-brake power."""
        if wheel_w >= 0.0:
            return PowerSplit(wheel_w, wheel_w, wheel_w / self.eta_t + self.p_aux, 0.0)
        absorbed = min(-wheel_w, self.p_regen_max)
        return PowerSplit(
            wheel_w, -absorbed, -self.eta_r * absorbed + self.p_aux, -wheel_w - absorbed
        )

    def battery_power_w(self, wheel_w: float) -> float:
        """Battery power for wheel power `wheel_w`, W (positive: discharging)."""
        return self.split(wheel_w).battery_w

    def motor_speed_radps(self, v_mps: float) -> float:
        """Motor angular speed at vehicle speed `v_mps`, rad/s."""
        return v_mps / self.wheel_radius_m * self.gear_ratio

    def motor_torque_speed(self, force_n: float, v_mps: float) -> tuple[float, float]:
        """Motor torque (N·m) and speed (rad/s) for tyre force `force_n` at speed `v_mps`;
        their product is the motor shaft power (P = T·ω of eq. IEC)."""
        omega = self.motor_speed_radps(v_mps)
        if omega <= 0.0:
            return force_n * self.wheel_radius_m / self.gear_ratio if force_n > 0 else 0.0, 0.0
        return self.split(force_n * v_mps).motor_w / omega, omega

    def step_energy(
        self,
        v0_mps: float,
        a_mps2: float,
        moving_s: float,
        dt_s: float,
        force_at: Callable[[float, float], float],
    ) -> StepEnergy:
        """Energies over a step of `dt_s` in which the vehicle moves for `moving_s` at constant
        acceleration `a_mps2` from `v0_mps`; `force_at(a, v)` is the tyre force (N)."""
        battery = self.p_aux * dt_s
        if moving_s <= 0.0:
            return StepEnergy(battery, 0.0, 0.0)
        h = moving_s / 4.0
        weights = (1.0, 4.0, 2.0, 4.0, 1.0)
        b = m = f = 0.0
        for k, w in enumerate(weights):
            v = max(v0_mps + a_mps2 * k * h, 0.0)
            p = self.split(force_at(a_mps2, v) * v)
            b += w * (p.battery_w - self.p_aux)
            m += w * p.motor_w
            f += w * p.friction_brake_w
        scale = h / 3.0
        return StepEnergy(battery + b * scale, m * scale, f * scale)


class AecMeter:
    """Running I.E.C. and A.E.C. of the paper (eqs. IEC, AEC), kWh/100 km."""

    def __init__(self) -> None:
        self.n = 0
        self.aec: float | None = None
        self.iec: float | None = None

    def update(self, motor_power_w: float, travelled_s: float, travelled_m: float) -> float | None:
        """Add one sample; returns the A.E.C. so far (None until the vehicle has moved)."""
        if travelled_m <= 0.0 or not math.isfinite(motor_power_w):
            self.iec = None
            return self.aec
        self.iec = motor_power_w * travelled_s / travelled_m / J_PER_M_PER_KWH_100KM
        self.n += 1
        prev = 0.0 if self.aec is None else self.aec
        # eq. AEC: AEC_{n+1} = (IEC_{n+1} + n·AEC_n) / (n + 1)
        self.aec = (self.iec + (self.n - 1) * prev) / self.n
        return self.aec
