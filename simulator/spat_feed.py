"""The SPaT the simulated controllers publish, when they publish it, and the epoch of a run.

When (`SpatFeed`): a controller publishes its `SpatUpdate` at time t when it has not published
yet, when the (merged) phase at t is not the one it last published in, or when `refresh_s` has
passed since its last publication — the rule by which the in-process edge refreshes its
`SignalState` (`FixedTimeController.signal_state`), so that a run through the services sees
the same signal data as one in process. Publication times never go backwards (the active map
refuses an update older than the current one).

Epoch: a run or a loop of `tla simulate` may be published at `epoch + t` (t: scenario time) so
that the site clock keeps increasing across runs and loops. When the epoch is a multiple of a
plan's cycle the published plan is the scenario's own; otherwise its offset is shifted by the
epoch (`shifted_plan`), so the published timing is the scenario's timing moved in time.
`common_cycle_s` is the least common multiple of the signals' cycles (ms resolution), or None
when there is none below `MAX_COMMON_CYCLE_S` (choice: a longer one would leave the site
without vehicles for too long between loops, and a jump of the site clock past the active map's
`max_ahead_s`, 300 s, would be refused); `epoch_after` then rounds epochs up to it.
"""

import math
from collections.abc import Iterable, Sequence

from services.common.signal_timing import spat_from_plan
from services.contract.models import FixedTimePlan, SpatUpdate
from simulator.signals import FixedTimeController

MAX_COMMON_CYCLE_S = 240.0
"""Longest common cycle used to round epochs, s (see the module docstring)."""
SOURCE = "tla-simulator"
"""`SpatUpdate.source` of the simulated controllers."""
_MS = 1000


def common_cycle_s(cycles: Iterable[float], limit_s: float = MAX_COMMON_CYCLE_S) -> float | None:
    """Least common multiple of `cycles` (s, compared at 1 ms), or None if a cycle is not a
    whole number of ms or the multiple exceeds `limit_s`. An empty list gives None."""
    lcm = 0
    for cycle in cycles:
        ms = round(cycle * _MS)
        if ms <= 0 or abs(ms - cycle * _MS) > 1e-6:
            return None
        lcm = ms if lcm == 0 else math.lcm(lcm, ms)
        if lcm > limit_s * _MS:
            return None
    return lcm / _MS if lcm else None


def epoch_after(t_s: float, cycle_s: float | None) -> float:
    """The smallest epoch >= `t_s`: a multiple of `cycle_s` when given, else `t_s` itself."""
    if cycle_s is None:
        return t_s
    return math.ceil(t_s / cycle_s - 1e-9) * cycle_s


def shifted_plan(plan: FixedTimePlan, epoch_s: float) -> FixedTimePlan:
    """`plan` as published at `epoch + t`: the same plan when the epoch is a multiple of its
    cycle, else its offset moved by the epoch (reduced modulo the cycle)."""
    shift = math.fmod(epoch_s, plan.cycle_s)
    if shift == 0.0:
        return plan
    offset = math.fmod(plan.offset_s + shift, plan.cycle_s)
    return plan.model_copy(update={"offset_s": offset + plan.cycle_s if offset < 0 else offset})


class SpatFeed:
    """Decides which controllers publish at a given time, and builds their updates."""

    def __init__(
        self,
        controllers: Sequence[FixedTimeController],
        refresh_s: float = 1.0,
        epoch_s: float = 0.0,
    ) -> None:
        if not (math.isfinite(refresh_s) and refresh_s > 0.0):
            raise ValueError(f"refresh_s must be > 0, got {refresh_s}")
        self.controllers = tuple(controllers)
        self.refresh_s = refresh_s
        self._epoch = epoch_s
        self._plans = {c.signal_id: shifted_plan(c.plan, epoch_s) for c in self.controllers}
        self._last_t: dict[str, float] = {}
        self._last_phase: dict[str, float] = {}
        self.last_t_s: float = -math.inf
        """Scenario time of the latest publication (-inf before the first)."""

    @property
    def epoch_s(self) -> float:
        """Published time minus scenario time, s."""
        return self._epoch

    def set_epoch(self, epoch_s: float, t_s: float) -> None:
        """Publish from now on at `epoch_s + t`; `t_s` is the scenario time of the new epoch at
        which the feed continues (every controller publishes again at its next call)."""
        self._epoch = epoch_s
        self._plans = {c.signal_id: shifted_plan(c.plan, epoch_s) for c in self.controllers}
        self._last_t.clear()
        self._last_phase.clear()
        self.last_t_s = t_s

    def updates(self, t_s: float) -> list[SpatUpdate]:
        """The updates published at scenario time `t_s` (stamped `epoch + t_s`); none if `t_s`
        is before the latest publication."""
        if t_s < self.last_t_s:
            return []
        out: list[SpatUpdate] = []
        for ctrl in self.controllers:
            sid = ctrl.signal_id
            phase_start = ctrl.phase_at(t_s).start_s
            last = self._last_t.get(sid)
            if (
                last is not None
                and phase_start == self._last_phase[sid]
                and t_s - last < self.refresh_s
            ):
                continue
            if last is not None and t_s == last:
                continue  # one update per timestamp (the active map refuses duplicates)
            self._last_t[sid] = t_s
            self._last_phase[sid] = phase_start
            out.append(spat_from_plan(sid, self._plans[sid], self._epoch + t_s, SOURCE))
        if out:
            self.last_t_s = t_s
        return out
