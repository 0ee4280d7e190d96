"""Longitudinal vehicle dynamics: the paper's one-degree-of-freedom model (eq. ProbFormulation).

    m·a + ½·ρ·A_f·C_d·v² + m·g·C_r = F,    F_min <= F <= F_max,    |F| <= μ·m·g,    v >= 0

F is the generalized longitudinal tyre force (traction > 0, braking < 0), μ the friction of the
road under the vehicle (scenario friction at the front's abscissa). Units: m, s, m/s, m/s², N.

Integration scheme (the paper is silent; chosen here and tested):
- the driver commands an acceleration once per control step (0.1 s by default) and a low-level
  controller holds that acceleration over the step, so the kinematics are exact for a constant
  acceleration: s += v·dt + ½·a·dt², v += a·dt;
- the command is first clamped to what the force limits allow, evaluated at the speed at the
  start of the step: F = m·a + R(v) must satisfy max(F_min, -μ·m·g) <= F <= min(F_max, μ·m·g),
  and a <= a_max (R is the resistance, drag plus rolling);
- braking never makes the vehicle roll backwards: if the speed would pass zero inside the step,
  the vehicle stops exactly at v = 0 at t_stop = v / |a| (s += v² / (2·|a|)) and stays at rest;
- at rest, rolling resistance does not push the vehicle backwards; a vehicle at rest (or
  slower than `REST_SPEED_MPS`) with a command <= 0 stops/stays at rest with F = 0 (the
  brakes hold it).
"""

import math
from dataclasses import dataclass

from services.contract.scenario import VehicleModel

G_MPS2 = 9.81
"""Gravitational acceleration, m/s²."""
REST_SPEED_MPS = 1e-3
"""A vehicle slower than this that is asked to brake is at rest (avoids a last step of
a huge deceleration over a vanishing speed)."""


@dataclass(frozen=True)
class VehicleState:
    """The state of the vehicle's front at time `t_s`: abscissa (m), speed (m/s)."""

    t_s: float
    s_m: float
    v_mps: float


@dataclass(frozen=True)
class StepResult:
    """One control step: the state at its end and what was applied during it.

    `a_mps2` is the acceleration held over the step; `force_n` the tyre force at the start of
    the step (m·a + R(v)); `requested_force_n` the force the command would have needed
    (before any limit); `friction_limited` / `force_limited` / `accel_limited` tell which limit
    clipped the command; `moving_s` is how long the vehicle moved during the step (dt, or the
    time until it stopped).
    """

    state: VehicleState
    a_mps2: float
    force_n: float
    requested_force_n: float
    friction_limited: bool
    force_limited: bool
    accel_limited: bool
    moving_s: float


class Longitudinal:
    """The paper's 1-DOF longitudinal model with force and tyre limits."""

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self.mass_kg = model.mass_kg
        self.k_drag = 0.5 * model.air_density_kgpm3 * model.frontal_area_m2 * model.drag_coefficient
        self.f_roll_n = model.mass_kg * G_MPS2 * model.rolling_resistance

    def resistance_n(self, v_mps: float) -> float:
        """Drag plus rolling resistance at speed `v_mps`, N (rolling only counts when moving)."""
        return self.k_drag * v_mps * v_mps + self.f_roll_n

    def force_for(self, a_mps2: float, v_mps: float) -> float:
        """Tyre force giving acceleration `a_mps2` at speed `v_mps`, N."""
        return self.mass_kg * a_mps2 + self.resistance_n(v_mps)

    def force_bounds(self, mu: float) -> tuple[float, float]:
        """(lowest, highest) tyre force, N: the powertrain/brake limits and μ·m·g."""
        grip = mu * self.mass_kg * G_MPS2
        return max(self.model.f_min_n, -grip), min(self.model.f_max_n, grip)

    def accel_bounds(self, v_mps: float, mu: float) -> tuple[float, float]:
        """(lowest, highest) acceleration reachable at speed `v_mps` on friction `mu`, m/s²."""
        f_lo, f_hi = self.force_bounds(mu)
        r = self.resistance_n(v_mps)
        a_hi = min((f_hi - r) / self.mass_kg, self.model.a_max_mps2)
        return (f_lo - r) / self.mass_kg, a_hi

    def steady_force_n(self, v_mps: float) -> float:
        """Force that holds speed `v_mps` constant (a = 0), N."""
        return self.resistance_n(v_mps)

    def step(self, state: VehicleState, a_cmd_mps2: float, dt_s: float, mu: float) -> StepResult:
        """Advance one control step of `dt_s` holding the (clamped) commanded acceleration."""
        if not math.isfinite(a_cmd_mps2):
            raise ValueError(f"acceleration command must be finite, got {a_cmd_mps2}")
        if dt_s <= 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        v0 = state.v_mps
        t1 = state.t_s + dt_s
        if v0 <= REST_SPEED_MPS and a_cmd_mps2 <= 0.0:
            # At rest and not asked to move: the brakes hold the vehicle.
            return StepResult(
                VehicleState(t1, state.s_m, 0.0), 0.0, 0.0, 0.0, False, False, False, 0.0
            )
        requested = self.force_for(a_cmd_mps2, v0)
        f_lo, f_hi = self.force_bounds(mu)
        force = min(max(requested, f_lo), f_hi)
        friction_limited = force != requested and (
            (requested > f_hi and f_hi < self.model.f_max_n)
            or (requested < f_lo and f_lo > self.model.f_min_n)
        )
        force_limited = force != requested and not friction_limited
        a = (force - self.resistance_n(v0)) / self.mass_kg
        accel_limited = False
        if a > self.model.a_max_mps2:
            a, accel_limited = self.model.a_max_mps2, True
            force = self.force_for(a, v0)
        if v0 <= 0.0 and a <= 0.0:
            # Cannot overcome rolling resistance from rest (no grip or no force): stay.
            return StepResult(
                VehicleState(t1, state.s_m, 0.0),
                0.0,
                0.0,
                requested,
                friction_limited,
                force_limited,
                accel_limited,
                0.0,
            )
        v1 = v0 + a * dt_s
        if v1 < 0.0:
            t_stop = v0 / -a
            s1 = state.s_m + v0 * t_stop / 2.0
            new = VehicleState(t1, s1, 0.0)
            moving = t_stop
        else:
            new = VehicleState(t1, state.s_m + v0 * dt_s + 0.5 * a * dt_s * dt_s, v1)
            moving = dt_s
        return StepResult(
            new, a, force, requested, friction_limited, force_limited, accel_limited, moving
        )


def stopping_distance_m(v_mps: float, decel_mps2: float) -> float:
    """Distance to stop from `v_mps` at constant deceleration `decel_mps2` (> 0), m."""
    return v_mps * v_mps / (2.0 * decel_mps2)
