"""Driver 2 of the paper with the optimal MTLA (NMPC): follows the optimal profile perfectly.

Edge half (`NmpcEdge`): the non-optimal MTLA decision (`simulator.drivers.mtla.MtlaAdvisor`,
same corridor cache), then `NmpcAdvisor.advise` on it: the State Constraints block and the OCP
of eq. ProbFormulation. One `NmpcAdvisor` (the built CasADi solvers) is shared by every
`NmpcDriver` of the process (`shared_advisor`); each vehicle keeps its own warm start under its
id, dropped at `reset`. μ for the horizon is the lowest of the map's friction on the stretch the
vehicle can reach in it.

Vehicle half (`NmpcFollower`), the paper's "follows the advice perfectly":
- with a successful NMPC advice: apply the optimal acceleration of the next node of its profile
  (node k + 1, k the control steps since the sample it answers), so the applied acceleration is
  the jerk-limited optimal one and stays continuous; the warning shown is the advice's;
- with a fallback advice (solver failed or too slow: its reason says so), an advice from an
  inactive MTLA (no light within its horizon, e.g. after the last light) or none yet: the
  non-optimal driver 2 (`AdviceFollower`, which drives like driver 1 without an advice), its
  acceleration rising by at most the vehicle's jerk bound per second (a smooth driver; braking
  is never delayed);
- a *guard* never lets it cross on red: the advice profile's predicted crossing of each light
  within sight must fall in a green (± `guard_window_s`); if it does not and one more step would
  leave the vehicle unable to stop before the line within the comfortable deceleration, the
  guard brakes at the kinematic deceleration that stops the front `stop_gap_m` before the line
  (until the light is passed or driver 1 would go), reported as `Command.guard_signal` (an
  advice defect).
"""

import dataclasses
import math

import numpy as np

from services.advisory.nmpc import NmpcAdvisor, NmpcParams, NmpcResult
from simulator.drivers.base import Advice, Command, DriverContext, EdgeSample, Observation
from simulator.drivers.common import DriverParams, LightLogic
from simulator.drivers.guard import GuardParams, StopLineGuard
from simulator.drivers.mtla import AdviceFollower, MtlaAdvisor

SIM_PARAMS = NmpcParams(deadline_ms=1e4)
"""The NMPC of the simulator: simulated time does not wait for the solver, so a wall-clock
deadline (`NmpcParams.deadline_ms`) would only make a run depend on the machine's load."""

_SHARED: dict[NmpcParams, NmpcAdvisor] = {}


def shared_advisor(params: NmpcParams | None = None) -> NmpcAdvisor:
    """The process's `NmpcAdvisor` for `params` (built on first use, then reused)."""
    key = params or SIM_PARAMS
    advisor = _SHARED.get(key)
    if advisor is None:
        advisor = NmpcAdvisor(key)
        _SHARED[key] = advisor
    return advisor


class NmpcEdge:
    """The edge half: MTLA decision, then the NMPC on it, for one vehicle."""

    def __init__(self, ctx: DriverContext, advisor: NmpcAdvisor) -> None:
        self.ctx = ctx
        self.mtla = MtlaAdvisor(ctx)
        self.advisor = advisor
        self.vehicle_id = ctx.vehicle.id
        advisor.forget(self.vehicle_id)
        self.v_top = max(seg.limit_mps for seg in ctx.road.speed_limit)

    def advise(self, sample: EdgeSample) -> NmpcResult:
        """One optimal-MTLA decision for the sample's (s, v, a, t)."""
        result = self.mtla.advise(sample)
        corridor = self.mtla.corridor(sample.t_s)
        p = self.advisor.params
        reach = sample.s_m + max(self.v_top, sample.v_mps) * p.horizon_s
        mu = corridor.mu.min_over(sample.s_m, min(reach, self.ctx.road.length_m))
        return self.advisor.advise(
            self.vehicle_id,
            mtla=result,
            signals=corridor.signals,
            s_m=sample.s_m,
            v_mps=max(sample.v_mps, 0.0),
            a_mps2=sample.a_mps2,
            t_s=sample.t_s,
            model=self.ctx.model,
            mu=mu,
        )


def advice_from_nmpc(res: NmpcResult, sample_t_s: float) -> Advice:
    """An `NmpcResult` as the simulator's `Advice` (profile = the optimal accelerations)."""
    mtla = res.mtla
    targets = tuple(p.signal_id for p in mtla.targets) if mtla is not None else ()
    v_ref = getattr(mtla, "v_ref_mps", None) if mtla is not None else None
    return Advice(
        sample_t_s=sample_t_s,
        warning=res.warning,
        reason=res.reason,
        v_ref_mps=v_ref,
        a_ref_mps2=res.a_next if res.success else getattr(mtla, "a_ref_mps2", None),
        targets=targets,
        profile_dt_s=res.dt_s,
        profile_a_mps2=tuple(float(x) for x in res.a),
        detail=res,
    )


def predicted_crossing_s(res: NmpcResult, line_m: float) -> float:
    """When the profile's front reaches `line_m` (linear between nodes), s; inf if it does not."""
    s = res.s
    idx = int(np.searchsorted(s, line_m, side="left"))
    if idx >= s.shape[0]:
        return math.inf
    if idx == 0:
        return res.t_s
    ds = s[idx] - s[idx - 1]
    frac = (line_m - s[idx - 1]) / ds if ds > 0.0 else 1.0
    return res.t_s + (idx - 1 + frac) * res.dt_s


class NmpcFollower:
    """The vehicle half of the NMPC-advised driver 2 (see the module docstring)."""

    def __init__(
        self,
        ctx: DriverContext,
        params: DriverParams | None = None,
        guard: GuardParams | None = None,
    ) -> None:
        self.ctx = ctx
        self.dt = ctx.dt_s
        self.logic = LightLogic(ctx, params)
        self.guard = StopLineGuard(ctx, self.logic, guard)
        self.fallback = AdviceFollower(ctx, params, guard)
        self.jerk_max = ctx.model.jerk_max_mps3

    def command(self, obs: Observation) -> Command:
        """Apply the next node's optimal acceleration, under the red-light guard."""
        adv = obs.advice
        res = adv.detail if adv is not None else None
        if (
            adv is None
            or not isinstance(res, NmpcResult)
            or not res.success
            or res.mtla is None
            or not res.mtla.active
        ):
            cmd = self.fallback.command(obs)
            a_up = obs.a_mps2 + self.jerk_max * self.dt
            if cmd.accel_mps2 > a_up:
                return dataclasses.replace(cmd, accel_mps2=a_up)
            return cmd
        logic, dt = self.logic, self.dt
        t, s, v = obs.t_s, obs.s_m, obs.v_mps
        k = round((t - adv.sample_t_s) / dt) + 1
        prof = adv.profile_a_mps2
        a = prof[min(max(k, 1), len(prof) - 1)]
        guard = self.guard
        guard.release_passed(s)
        guard_signal: str | None = None
        a_cmd = a
        for light in logic.lights_ahead(s):
            gap = light.s_m - s
            b = logic.braking_limit(s, light.s_m)
            if light.signal_id not in guard.latched:
                tc = predicted_crossing_s(res, light.s_m)
                if not guard.latch(light, tc, v_mps=v, a_mps2=a, gap_m=gap, b_mps2=b):
                    continue  # green at the crossing, or still time: the next advice may fix it
                guard_signal = light.signal_id
            t_arr = gap / v if v > 0.0 else math.inf
            brake = guard.hold(light, t, arrival_in_s=t_arr, v_mps=v, gap_m=gap, b_mps2=b)
            if brake is not None:
                a_cmd = min(a_cmd, brake)
        if not math.isfinite(a_cmd):
            a_cmd = -1e3
        return Command(
            accel_mps2=a_cmd,
            warning=adv.warning,
            v_ref_mps=adv.v_ref_mps,
            a_ref_mps2=a,
            guard_signal=guard_signal,
        )


class NmpcDriver:
    """Driver 2 advised by the optimal MTLA (NMPC)."""

    name = "nmpc"
    advised = True

    def __init__(
        self, params: NmpcParams | None = None, driver_params: DriverParams | None = None
    ) -> None:
        self.params = params
        self.driver_params = driver_params

    def reset(self, ctx: DriverContext) -> None:
        """Fresh MTLA state and warm start (the shared solvers are kept) for one vehicle."""
        self.edge = NmpcEdge(ctx, shared_advisor(self.params))
        self.follower = NmpcFollower(ctx, self.driver_params)

    def advise(self, sample: EdgeSample) -> Advice:
        """Edge half: the optimal-MTLA decision for this sample."""
        return advice_from_nmpc(self.edge.advise(sample), sample.t_s)

    def command(self, obs: Observation) -> Command:
        """Vehicle half: follow the optimal profile (see `NmpcFollower`)."""
        return self.follower.command(obs)
