"""Localization filter: the abscissa s the advice is computed for (paper "Localization" block).

A raw map-matched GPS fix is noisy (metres). Fed straight to the MTLA, a vehicle standing at a red
light can see its position jump past the stop line, after which the advice plans for the next
light and tells it to creep forward into the red (seen in simulation with σ = 3 m GPS noise).
So each vehicle's s is filtered, with the CAN speed as odometry:

    s_pred = s_prev + ½ (v_prev + v) · Δt                      (dead reckoning)
    s      = s_pred + k · (s_gps − s_pred)                      (k = `gain`, 0 < k <= 1)
    s      = s_pred            if v < `slow_mps`                (slow: odometry only)
    s      = max(s, s_prev)                                     (vehicles do not reverse)

At low speed the fix is not used at all: its noise is then far larger than the distance
travelled, while the CAN speed still says exactly how far a creeping vehicle moved (holding s
instead made it lag a creeping vehicle by ~0.3 m, enough to brake at the friction limit 0.7 m
before a line); a standing vehicle (v = 0) does not move.
The filter resets to the fix itself on the first fix, on a change of road, when time goes
backwards, and after a gap longer than `max_gap_s`. With exact fixes and speeds (no noise) it
returns the fix's s, so the in-process and Zenoh runs of a noiseless scenario agree.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class LocalizationParams:
    """Tuning of `LocalizationFilter` (SI units)."""

    gain: float = 0.2
    """weight of a new fix against dead reckoning (1: no filtering)"""
    slow_mps: float = 2.0
    """below this CAN speed s follows the odometry only (fixes ignored), m/s"""
    max_gap_s: float = 2.0
    """a longer silence resets the filter to the next fix, s"""

    def __post_init__(self) -> None:
        if not 0.0 < self.gain <= 1.0:
            raise ValueError(f"gain must be in (0, 1], got {self.gain}")
        if self.slow_mps < 0.0 or self.max_gap_s <= 0.0:
            raise ValueError("slow_mps must be >= 0 and max_gap_s > 0")


class LocalizationFilter:
    """One vehicle's filtered abscissa (see the module docstring)."""

    def __init__(self, params: LocalizationParams | None = None) -> None:
        self.params = params or LocalizationParams()
        self.road_id: str | None = None
        self.s_m = 0.0
        self.t_s = 0.0
        self.v_mps = 0.0

    def reset(self) -> None:
        """Forget the state (the next fix is taken as it is)."""
        self.road_id = None

    def update(self, road_id: str, s_gps_m: float, t_s: float, v_mps: float) -> float:
        """The filtered abscissa (m) for a fix at `s_gps_m` on `road_id` at `t_s` (s), with the
        vehicle's speed `v_mps` (m/s)."""
        p = self.params
        dt = t_s - self.t_s
        if self.road_id != road_id or dt < 0.0 or dt > p.max_gap_s:
            s = s_gps_m
        else:
            s_pred = self.s_m + 0.5 * (self.v_mps + v_mps) * dt
            s = s_pred if v_mps < p.slow_mps else s_pred + p.gain * (s_gps_m - s_pred)
            s = max(s, self.s_m)
        self.road_id, self.s_m, self.t_s, self.v_mps = road_id, s, t_s, v_mps
        return s
