"""Fixed-time signal controllers of a scenario: the ground truth of the lights and their SPaT.

A controller answers "which colour at time t" with plain arithmetic (it is asked every step by
the drivers and the crossing check), and produces the contract messages through
`services.common.signal_timing`: a `SpatUpdate` (current event, the following ones and the
plan) as a controller publishes it, and a `SignalState` as the active map would hold it.

Consecutive phases of one colour are merged (no switch happens between them); yellow is its own
colour here, and every consumer counts it as red (paper, hypothesis 3).
"""

import bisect
import math
from dataclasses import dataclass

from services.common.signal_timing import signal_state_from_plan, spat_from_plan
from services.contract.models import FixedTimePlan, PlanColour, SignalState, SpatUpdate
from services.contract.scenario import Scenario, SignalSpec


@dataclass(frozen=True)
class Phase:
    """One (merged) phase: colour over [start_s, end_s), scenario seconds (end may be inf)."""

    colour: PlanColour
    start_s: float
    end_s: float


class FixedTimeController:
    """One fixed-time light: its phase list starts at `offset_s + k·cycle_s` for every k.

    `signal_state(t)` caches the `SignalState` and rebuilds it only when the current phase
    changes or `refresh_s` has passed since it was built (a SPaT refresh), so that a run does
    not validate pydantic models at every step.
    """

    def __init__(self, spec: SignalSpec, road_id: str, refresh_s: float = 1.0) -> None:
        self.signal_id = spec.id
        self.road_id = road_id
        self.s_m = spec.s_m
        self.plan: FixedTimePlan = spec.plan()
        self.refresh_s = refresh_s
        self._cycle = spec.cycle_s
        self._offset = spec.offset_s
        self._colours = [p.state for p in spec.phases]
        ends, acc = [], 0.0
        for p in spec.phases:
            acc += p.duration_s
            ends.append(acc)
        ends[-1] = self._cycle
        self._ends = ends
        self._constant = len(set(self._colours)) == 1
        self._cached: SignalState | None = None
        self._cached_phase_start = math.nan
        self._cached_at = -math.inf

    def _index(self, t_s: float) -> tuple[int, float]:
        """Index of the plan phase containing t and the start time of that plan phase."""
        k_cycle = math.floor((t_s - self._offset) / self._cycle)
        cycle_start = self._offset + k_cycle * self._cycle
        u = t_s - cycle_start
        k = min(bisect.bisect_right(self._ends, u), len(self._ends) - 1)
        start = cycle_start + (self._ends[k - 1] if k > 0 else 0.0)
        return k, start

    def colour_at(self, t_s: float) -> PlanColour:
        """Colour shown at scenario time `t_s`."""
        return self._colours[self._index(t_s)[0]]

    def phase_at(self, t_s: float) -> Phase:
        """The merged phase containing `t_s` (same-colour neighbours joined)."""
        colour = self.colour_at(t_s)
        if self._constant:
            return Phase(colour, -math.inf, math.inf)
        n = len(self._colours)
        k, start = self._index(t_s)
        end = start + (self._ends[k] - (self._ends[k - 1] if k > 0 else 0.0))
        j = (k - 1) % n
        while self._colours[j] == colour:
            start -= self._duration(j)
            j = (j - 1) % n
        j = (k + 1) % n
        while self._colours[j] == colour:
            end += self._duration(j)
            j = (j + 1) % n
        return Phase(colour, start, end)

    def _duration(self, k: int) -> float:
        return self._ends[k] - (self._ends[k - 1] if k > 0 else 0.0)

    def green_over(self, t0_s: float, t1_s: float) -> bool:
        """True if the light is green during the whole of [t0_s, t1_s]."""
        phase = self.phase_at(t0_s)
        return phase.colour == "green" and phase.end_s > t1_s

    def phases(self, t0_s: float, t1_s: float) -> list[Phase]:
        """The merged phases overlapping [t0_s, t1_s], clipped to it (for time-space plots)."""
        out: list[Phase] = []
        t = t0_s
        while t < t1_s:
            ph = self.phase_at(t)
            end = min(ph.end_s, t1_s)
            if end > t:
                out.append(Phase(ph.colour, t, end))
                t = end
            else:  # a rounding stall exactly at a boundary
                t = math.nextafter(t, math.inf)
        return out

    def next_green_start(self, t_s: float) -> float:
        """Start of the next green at or after `t_s` (`t_s` itself if green), s; inf if never."""
        if self._constant:
            return t_s if self._colours[0] == "green" else math.inf
        t = t_s
        for _ in range(2 * len(self._colours) + 2):
            ph = self.phase_at(t)
            if ph.colour == "green":
                return max(ph.start_s, t_s)
            t = ph.end_s
        return math.inf

    def spat(self, t_s: float) -> SpatUpdate:
        """The `SpatUpdate` this controller publishes at `t_s` (events and plan)."""
        return spat_from_plan(self.signal_id, self.plan, t_s)

    def signal_state(self, t_s: float) -> SignalState:
        """The active map's view of this light at `t_s` (cached, see the class docstring)."""
        phase_start = self.phase_at(t_s).start_s
        if (
            self._cached is None
            or phase_start != self._cached_phase_start
            or t_s - self._cached_at >= self.refresh_s
            or t_s < self._cached_at
        ):
            self._cached = signal_state_from_plan(
                self.signal_id, self.road_id, self.s_m, self.plan, t_s
            )
            self._cached_phase_start = phase_start
            self._cached_at = t_s
        return self._cached


def controllers_from_scenario(
    scenario: Scenario, refresh_s: float = 1.0
) -> tuple[FixedTimeController, ...]:
    """One controller per scenario signal, ordered by stop-line abscissa."""
    return tuple(
        FixedTimeController(spec, scenario.road.id, refresh_s) for spec in scenario.signals_by_s()
    )
