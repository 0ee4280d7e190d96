"""The stop-line guard of the advised drivers (`AdviceFollower`, `NmpcFollower`).

A light the advice plans to pass is trusted while the advice's predicted crossing of its stop
line falls in a green (± `guard_window_s`). When it does not, and one more control step of the
commanded acceleration would leave the vehicle unable to stop before the line within the
comfortable deceleration, the guard *latches* the light: it then brakes at the kinematic
deceleration that stops the front `stop_gap_m` before the line, for as long as driver 1 would
stop (`LightLogic.must_stop`); when driver 1 would go, or the line is passed, the latch is
released. Each latch is an advice defect (`Command.guard_signal`).
"""

import dataclasses
import math

from simulator.drivers.base import DriverContext
from simulator.drivers.common import LightLogic
from simulator.signals import FixedTimeController


@dataclasses.dataclass(frozen=True)
class GuardParams:
    """The stop-line guard of an advised driver."""

    guard_window_s: float = 0.2
    """the light must be green this long before and after the predicted crossing, s"""


class StopLineGuard:
    """The latched lights of one vehicle, and the guard's two decisions (module docstring)."""

    def __init__(
        self, ctx: DriverContext, logic: LightLogic, params: GuardParams | None = None
    ) -> None:
        self.logic = logic
        self.params = params or GuardParams()
        self.dt = ctx.dt_s
        self.latched: set[str] = set()
        self._line = {c.signal_id: c.s_m for c in ctx.signals}

    def release_passed(self, s_m: float) -> None:
        """Forget the latches of lights whose stop line is not ahead of `s_m` (m)."""
        self.latched = {sid for sid in self.latched if self._line[sid] > s_m}

    def latch(
        self,
        light: FixedTimeController,
        crossing_t_s: float,
        *,
        v_mps: float,
        a_mps2: float,
        gap_m: float,
        b_mps2: float,
    ) -> bool:
        """Latch `light` (and return True) if the predicted crossing at `crossing_t_s` (s; inf:
        never) is not green ± the window and, after one more step at `a_mps2`, stopping before
        the line `gap_m` ahead would need more than `b_mps2`; False: still time, the next advice
        may correct it."""
        w = self.params.guard_window_s
        if math.isinf(crossing_t_s) or light.green_over(crossing_t_s - w, crossing_t_s + w):
            return False
        dt = self.dt
        v1 = max(v_mps + a_mps2 * dt, 0.0)
        gap1 = gap_m - (v_mps * dt + 0.5 * a_mps2 * dt * dt)
        if self.logic.kinematic_decel(v1, gap1) <= b_mps2:
            return False
        self.latched.add(light.signal_id)
        return True

    def hold(
        self,
        light: FixedTimeController,
        t_s: float,
        *,
        arrival_in_s: float,
        v_mps: float,
        gap_m: float,
        b_mps2: float,
    ) -> float | None:
        """For a latched `light`: the braking acceleration (m/s², negative) while driver 1
        would stop for it; None, and the latch released, when driver 1 would go."""
        logic = self.logic
        if logic.must_stop(
            light, t_s, arrival_in_s=arrival_in_s, v_mps=v_mps, gap_m=gap_m, b_mps2=b_mps2
        ):
            return -logic.kinematic_decel(v_mps, gap_m)
        self.latched.discard(light.signal_id)
        return None
