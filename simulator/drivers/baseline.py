"""Driver 1 of the paper: no advice; keeps its initial speed, stops at red, drives off at green.

The behaviour at lights is `simulator.drivers.common.LightLogic` (IDM-like approach to the stop
line, yellow counts as red, never crosses on red when it can stop).
"""

from simulator.drivers.base import Advice, Command, DriverContext, EdgeSample, Observation
from simulator.drivers.common import DriverParams, LightLogic, desired_speed_mps


class BaselineDriver:
    """The unadvised driver ("driver 1")."""

    name = "baseline"
    advised = False

    def __init__(self, params: DriverParams | None = None) -> None:
        self.params = params

    def reset(self, ctx: DriverContext) -> None:
        """Prepare for one vehicle: its desired speed is its entry speed."""
        self.logic = LightLogic(ctx, self.params)
        self.v_des = desired_speed_mps(ctx)

    def advise(self, sample: EdgeSample) -> Advice | None:
        """No advice for driver 1."""
        return None

    def command(self, obs: Observation) -> Command:
        """Free road towards the desired speed, stopping for the lights it sees."""
        return Command(self.logic.baseline_accel(obs.t_s, obs.s_m, obs.v_mps, self.v_des))
