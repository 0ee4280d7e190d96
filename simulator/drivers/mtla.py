"""Driver 2 of the paper with the non-optimal MTLA: follows the advice perfectly.

Edge half (`MtlaAdvisor`): `advise_mtla(corridor, s, v, t, params, previous)` for each sample,
with the corridor built by `Corridor.from_map(road, [signal_state_from_plan(...)], friction)`.
The corridor is rebuilt only when a signal's cached `SignalState` changes (a phase change or a
SPaT refresh, `FixedTimeController.signal_state`), so a decision touches no pydantic model.

Vehicle half (`AdviceFollower`), the paper's "follows the advice perfectly":
- with a v_ref and a_ref: apply a_ref until the speed reaches v_ref (never overshooting it
  within a step), then hold v_ref (a = 0); the warning shown is the advice's;
- without (no advice yet, inactive, stale SPaT): drive like driver 1 (baseline free road);
- lights the advice does not plan to pass on green (not in its targets) are handled like
  driver 1 does (`LightLogic.must_stop`, predicted arrival under the advised profile);
- lights it does plan to pass are protected by a *guard*: if, continuing the advised profile,
  the front would cross the line when the light is not green (± `guard_window_s`), and one more
  step of it would leave the vehicle unable to stop before the line within the comfortable
  deceleration, the guard takes over and brakes at the kinematic deceleration that stops the
  front `stop_gap_m` before the line, until the light is passed or driver 1 would go. Each such
  takeover is an advice defect, reported as `Command.guard_signal` (summary
  `guard_interventions`).
"""

import math

from services.advisory.mtla import Corridor, MtlaParams, MtlaResult, advise_mtla
from services.contract.models import SignalState
from simulator.drivers.base import Advice, Command, DriverContext, EdgeSample, Observation
from simulator.drivers.common import (
    DriverParams,
    LightLogic,
    arrival_time_s,
    desired_speed_mps,
)
from simulator.drivers.guard import GuardParams, StopLineGuard


class MtlaAdvisor:
    """The edge half: the MTLA decision for one vehicle, with its `previous` result."""

    def __init__(self, ctx: DriverContext, params: MtlaParams | None = None) -> None:
        self.ctx = ctx
        self.params = params or MtlaParams()
        self.previous: MtlaResult | None = None
        self._states: tuple[SignalState, ...] = ()
        self._corridor: Corridor | None = None

    def corridor(self, t_s: float) -> Corridor:
        """The corridor at `t_s` (rebuilt only when a signal state changed)."""
        states = tuple(c.signal_state(t_s) for c in self.ctx.signals)
        if (
            self._corridor is None
            or len(states) != len(self._states)
            or any(a is not b for a, b in zip(states, self._states, strict=True))
        ):
            self._corridor = Corridor.from_map(self.ctx.road, states, self.ctx.friction_profile)
            self._states = states
        return self._corridor

    def advise(self, sample: EdgeSample) -> MtlaResult:
        """One MTLA decision for the sample's (s, v, t)."""
        result = advise_mtla(
            self.corridor(sample.t_s),
            sample.s_m,
            max(sample.v_mps, 0.0),
            sample.t_s,
            self.params,
            self.previous,
        )
        self.previous = result
        return result


def advice_from_mtla(result: MtlaResult, sample_t_s: float) -> Advice:
    """An `MtlaResult` as the simulator's `Advice`."""
    return Advice(
        sample_t_s=sample_t_s,
        warning=result.warning,
        reason=result.reason,
        v_ref_mps=result.v_ref_mps,
        a_ref_mps2=result.a_ref_mps2,
        targets=tuple(p.signal_id for p in result.targets),
        detail=result,
    )


def follow_accel(v_mps: float, v_ref_mps: float, a_ref_mps2: float, dt_s: float) -> float:
    """Apply a_ref until v reaches v_ref (landing on it exactly), then hold (a = 0)."""
    if a_ref_mps2 > 0.0 and v_mps < v_ref_mps:
        return min(a_ref_mps2, (v_ref_mps - v_mps) / dt_s)
    if a_ref_mps2 < 0.0 and v_mps > v_ref_mps:
        return max(a_ref_mps2, (v_ref_mps - v_mps) / dt_s)
    return 0.0


class AdviceFollower:
    """The vehicle half of an advised driver 2 (see the module docstring)."""

    def __init__(
        self,
        ctx: DriverContext,
        params: DriverParams | None = None,
        guard: GuardParams | None = None,
    ) -> None:
        self.ctx = ctx
        self.logic = LightLogic(ctx, params)
        self.guard = StopLineGuard(ctx, self.logic, guard)
        self.v_des = desired_speed_mps(ctx)
        self.dt = ctx.dt_s

    def command(self, obs: Observation) -> Command:
        """Follow the last advice; driver 1's rules for lights it does not plan; the guard."""
        logic, dt = self.logic, self.dt
        t, s, v = obs.t_s, obs.s_m, obs.v_mps
        adv = obs.advice
        following = adv is not None and adv.v_ref_mps is not None and adv.a_ref_mps2 is not None
        if adv is not None and following:
            v_ref, a_ref = float(adv.v_ref_mps), float(adv.a_ref_mps2)  # type: ignore[arg-type]
            a = follow_accel(v, v_ref, a_ref, dt)
            a_pred = a_ref if (v_ref - v) * a_ref > 0.0 else 0.0
            v_pred = v_ref if a_pred != 0.0 else v
            targets: tuple[str, ...] = adv.targets
        else:
            a = logic.free_accel(v, self.v_des)
            v_ref = a_ref = math.nan
            v_pred = self.v_des
            a_pred = logic.params.predict_accel_fraction * logic.a_c if v < v_pred else 0.0
            targets = ()
        guard = self.guard
        guard.release_passed(s)
        guard_signal: str | None = None
        a_cmd = a
        for light in logic.lights_ahead(s):
            gap = light.s_m - s
            t_arr = arrival_time_s(gap, v, a_pred, v_pred)
            b = logic.braking_limit(s, light.s_m)
            if light.signal_id in targets and light.signal_id not in guard.latched:
                if not guard.latch(light, t + t_arr, v_mps=v, a_mps2=a, gap_m=gap, b_mps2=b):
                    continue  # green at the crossing, or still time: the next advice may fix it
                guard_signal = light.signal_id
            if light.signal_id in guard.latched:
                brake = guard.hold(light, t, arrival_in_s=t_arr, v_mps=v, gap_m=gap, b_mps2=b)
                if brake is not None:
                    a_cmd = min(a_cmd, brake)
                continue
            if logic.must_stop(light, t, arrival_in_s=t_arr, v_mps=v, gap_m=gap, b_mps2=b):
                a_cmd = min(a_cmd, logic.stop_accel(v, gap, self.v_des, b))
        if not math.isfinite(a_cmd):
            a_cmd = -1e3
        return Command(
            accel_mps2=a_cmd,
            warning=adv.warning if adv is not None else "none",
            v_ref_mps=None if math.isnan(v_ref) else v_ref,
            a_ref_mps2=None if math.isnan(a_ref) else a_ref,
            guard_signal=guard_signal,
        )


class MtlaDriver:
    """Driver 2 advised by the non-optimal MTLA."""

    name = "mtla"
    advised = True

    def __init__(
        self, params: MtlaParams | None = None, driver_params: DriverParams | None = None
    ) -> None:
        self.params = params
        self.driver_params = driver_params

    def reset(self, ctx: DriverContext) -> None:
        """Fresh advisor (no `previous`) and follower for one vehicle."""
        self.advisor = MtlaAdvisor(ctx, self.params)
        self.follower = AdviceFollower(ctx, self.driver_params)

    def advise(self, sample: EdgeSample) -> Advice:
        """Edge half: the MTLA decision for this sample."""
        return advice_from_mtla(self.advisor.advise(sample), sample.t_s)

    def command(self, obs: Observation) -> Command:
        """Vehicle half: follow the advice (see `AdviceFollower`)."""
        return self.follower.command(obs)
