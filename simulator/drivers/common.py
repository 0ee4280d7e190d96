"""How simulated drivers drive and stop at lights (the paper's driver 1; driver 2's fallback).

The paper only says driver 1 "keeps its initial speed", stops at red and drives off at green.
Choices made here (tested in tests/unit/simulator/test_drivers.py):

- free road: the IDM free-road term a = a_c·(1 - (v/v_des)^δ), clipped to [-b, a_c], with
  a_c, b the vehicle model's comfortable acceleration and deceleration;
- a light is looked at once its stop line is within `sight_m`; the driver knows the light's
  current colour and, when green, how long it stays green (a countdown — the yellow plays that
  role in reality). Yellow counts as red;
- it stops for a light if the light is not green now, or if it would not reach the line at
  least `go_margin_s` before the green ends (predicted arrival: accelerating at
  `predict_accel_fraction`·a_c up to its desired speed, or holding its speed) — unless it is in
  the dilemma zone (stopping would need more than the comfortable deceleration) and still
  reaches the line before the green ends: then it goes;
- stopping is an IDM approach to a standing obstacle at the stop line (gap = line - front,
  s0 = `stop_gap_m`, time gap `time_headway_s`), its braking capped at the comfortable b; when
  even b is not enough (the kinematic deceleration v²/(2·(gap - s0)) exceeds b) it brakes
  exactly that kinematic deceleration, which stops the front `stop_gap_m` before the line;
- b is lowered on slippery road to `friction_safety`·μ_min·g, μ_min the lowest friction
  between the front and the line.

So a driver that can stop never crosses a stop line on red; one that would need more than the
vehicle's limits to stop crosses, and the runner counts it.
"""

import math
from dataclasses import dataclass

from simulator.drivers.base import DriverContext
from simulator.signals import FixedTimeController
from simulator.vehicle import G_MPS2


@dataclass(frozen=True)
class DriverParams:
    """Behaviour of the simulated driver at lights (units in the names)."""

    sight_m: float = 250.0
    """A light is taken into account once its stop line is this close, m."""
    stop_gap_m: float = 1.0
    """Where the front stops before the stop line (IDM s0), m."""
    time_headway_s: float = 1.0
    """IDM time gap towards a stop line, s."""
    idm_delta: float = 4.0
    """IDM free-road exponent δ."""
    go_margin_s: float = 1.0
    """Go on green only if reaching the line at least this long before it ends, s."""
    predict_accel_fraction: float = 0.5
    """Fraction of the comfortable acceleration assumed when predicting the arrival."""
    friction_safety: float = 0.8
    """Usable fraction of μ·g when braking."""


def arrival_time_s(gap_m: float, v_mps: float, a_mps2: float, v_target_mps: float) -> float:
    """Time to cover `gap_m` starting at `v_mps`, changing speed at `a_mps2` until
    `v_target_mps`, then holding it (the UAM + CSM profile); inf if never reached."""
    if gap_m <= 0.0:
        return 0.0
    if a_mps2 > 0.0 and v_mps < v_target_mps:
        d_acc = (v_target_mps**2 - v_mps**2) / (2.0 * a_mps2)
        if d_acc >= gap_m:
            return (-v_mps + math.sqrt(v_mps * v_mps + 2.0 * a_mps2 * gap_m)) / a_mps2
        return (v_target_mps - v_mps) / a_mps2 + (gap_m - d_acc) / v_target_mps
    if a_mps2 < 0.0 and v_mps > v_target_mps:
        d_dec = (v_mps**2 - v_target_mps**2) / (-2.0 * a_mps2)
        if d_dec >= gap_m:
            disc = max(v_mps * v_mps + 2.0 * a_mps2 * gap_m, 0.0)
            return (v_mps - math.sqrt(disc)) / -a_mps2
        if v_target_mps <= 0.0:
            return math.inf
        return (v_mps - v_target_mps) / -a_mps2 + (gap_m - d_dec) / v_target_mps
    return gap_m / v_mps if v_mps > 0.0 else math.inf


def desired_speed_mps(ctx: DriverContext) -> float:
    """The speed driver 1 keeps: its entry speed, capped at the road's limit at entry; a
    vehicle entering at rest wants the limit (choice: the paper's vehicles enter moving)."""
    limit = ctx.road.limit_at(ctx.vehicle.start_s_m)
    v0 = ctx.vehicle.v0_kmh / 3.6
    return min(v0, limit) if v0 > 0.0 else limit


class LightLogic:
    """Free driving and stopping at lights (see the module docstring)."""

    def __init__(self, ctx: DriverContext, params: DriverParams | None = None) -> None:
        self.ctx = ctx
        self.params = params or DriverParams()
        self.a_c = ctx.model.a_comfort_mps2
        self.b_c = ctx.model.d_comfort_mps2
        self.signals = ctx.signals

    def lights_ahead(self, s_m: float) -> list[FixedTimeController]:
        """Lights whose stop line is ahead of the front and within sight."""
        sight = self.params.sight_m
        return [c for c in self.signals if s_m < c.s_m <= s_m + sight]

    def next_light(self, s_m: float) -> FixedTimeController | None:
        """The first light whose stop line is ahead of the front (any distance)."""
        for c in self.signals:
            if c.s_m > s_m:
                return c
        return None

    def braking_limit(self, s_m: float, line_m: float) -> float:
        """Comfortable deceleration usable between the front and the line, m/s² (at least
        0.05, so that a driver on ice still plans a stop)."""
        mu = self.ctx.friction.min_between(s_m, line_m)
        return max(min(self.b_c, self.params.friction_safety * mu * G_MPS2), 0.05)

    def free_accel(self, v_mps: float, v_des_mps: float) -> float:
        """IDM free-road acceleration towards `v_des_mps`, clipped to [-b, a_c]."""
        if v_des_mps <= 0.0:
            return -self.b_c if v_mps > 0.0 else 0.0
        a = self.a_c * (1.0 - float((v_mps / v_des_mps) ** self.params.idm_delta))
        return min(max(a, -self.b_c), self.a_c)

    def kinematic_decel(self, v_mps: float, gap_m: float) -> float:
        """Constant deceleration that stops the front `stop_gap_m` before the line, m/s²
        (inf if the front is already at or past that point while moving)."""
        room = gap_m - self.params.stop_gap_m
        if v_mps <= 0.0:
            return 0.0
        if room <= 1e-9:
            return math.inf
        return v_mps * v_mps / (2.0 * room)

    def stop_accel(self, v_mps: float, gap_m: float, v_des_mps: float, b_mps2: float) -> float:
        """Acceleration of an IDM-like approach to a stop line `gap_m` ahead (see module doc)."""
        p = self.params
        if v_mps <= 0.0 and gap_m <= p.stop_gap_m + 0.05:
            return 0.0
        b_kin = self.kinematic_decel(v_mps, gap_m)
        if b_kin > b_mps2:
            return -b_kin if math.isfinite(b_kin) else -1e3
        v_ratio = float((v_mps / v_des_mps) ** p.idm_delta) if v_des_mps > 0.0 else 1.0
        s_star = p.stop_gap_m + max(
            0.0, v_mps * p.time_headway_s + v_mps * v_mps / (2.0 * math.sqrt(self.a_c * b_mps2))
        )
        a = self.a_c * (1.0 - v_ratio - (s_star / max(gap_m, 1e-3)) ** 2)
        return min(max(a, -b_mps2), self.a_c)

    def must_stop(
        self,
        light: FixedTimeController,
        t_s: float,
        *,
        arrival_in_s: float,
        v_mps: float,
        gap_m: float,
        b_mps2: float,
    ) -> bool:
        """True if the driver stops for `light` (stop line `gap_m` ahead, speed `v_mps`,
        predicted arrival `arrival_in_s` from `t_s`, comfortable deceleration `b_mps2`).

        Not green now: stop. Green: go if arriving `go_margin_s` before the green ends; in the
        dilemma zone (stopping would need more than `b_mps2`) go if arriving before it ends at
        all; otherwise stop.
        """
        phase = light.phase_at(t_s)
        if phase.colour != "green":
            return True
        t_arr = t_s + arrival_in_s
        if t_arr <= phase.end_s - self.params.go_margin_s:
            return False
        return not (self.kinematic_decel(v_mps, gap_m) > b_mps2 and t_arr < phase.end_s)

    def predicted_arrival_s(self, gap_m: float, v_mps: float, v_des_mps: float) -> float:
        """Arrival time at a line `gap_m` ahead under free driving (see `must_stop`)."""
        a = self.params.predict_accel_fraction * self.a_c if v_mps < v_des_mps else 0.0
        return arrival_time_s(gap_m, v_mps, a, v_des_mps)

    def baseline_accel(self, t_s: float, s_m: float, v_mps: float, v_des_mps: float) -> float:
        """Driver 1's acceleration: free road, then the strictest stop among the lights seen."""
        a = self.free_accel(v_mps, v_des_mps)
        for light in self.lights_ahead(s_m):
            gap = light.s_m - s_m
            b = self.braking_limit(s_m, light.s_m)
            t_arr = self.predicted_arrival_s(gap, v_mps, v_des_mps)
            if self.must_stop(light, t_s, arrival_in_s=t_arr, v_mps=v_mps, gap_m=gap, b_mps2=b):
                a = min(a, self.stop_accel(v_mps, gap, v_des_mps, b))
        return a
