"""Driver behaviour: the baseline at lights (IDM-like stop, drive-off, dilemma zone), the
advice follower and its guard against a defective advice, the registry."""

import math
from collections.abc import Callable

import numpy as np
import pytest

from services.contract.scenario import Scenario
from services.geometry.road import road_from_scenario
from simulator.drivers import DRIVERS, DriverUnavailableError, lazy, make_driver
from simulator.drivers.base import Advice, Command, DriverContext, EdgeSample, Observation
from simulator.drivers.baseline import BaselineDriver
from simulator.drivers.common import LightLogic, arrival_time_s
from simulator.drivers.mtla import AdviceFollower, follow_accel
from simulator.friction import FrictionMap
from simulator.runner import RunConfig, run_vehicle
from simulator.signals import controllers_from_scenario

ScenarioFactory = Callable[..., Scenario]


def test_arrival_time_by_hand() -> None:
    assert arrival_time_s(100.0, 10.0, 0.0, 10.0) == pytest.approx(10.0)
    assert arrival_time_s(100.0, 0.0, 2.0, 20.0) == pytest.approx(10.0)
    assert arrival_time_s(150.0, 0.0, 2.0, 10.0) == pytest.approx(5.0 + 125.0 / 10.0)
    assert arrival_time_s(50.0, 10.0, -1.0, 0.0) == pytest.approx(10.0)
    assert arrival_time_s(60.0, 10.0, -1.0, 5.0) == pytest.approx(5.0 + 22.5 / 5.0)
    assert math.isinf(arrival_time_s(100.0, 10.0, -1.0, 0.0))
    assert math.isinf(arrival_time_s(10.0, 0.0, 0.0, 0.0))
    assert arrival_time_s(0.0, 0.0, 0.0, 0.0) == 0.0


def test_follow_lands_on_v_ref_and_holds() -> None:
    assert follow_accel(10.0, 12.0, 1.0, 0.1) == 1.0
    assert follow_accel(11.95, 12.0, 1.0, 0.1) == pytest.approx(0.5)
    assert follow_accel(12.0, 12.0, 1.0, 0.1) == 0.0
    assert follow_accel(12.0, 8.0, -2.0, 0.1) == -2.0
    assert follow_accel(8.1, 8.0, -2.0, 0.1) == pytest.approx(-1.0)
    assert follow_accel(10.0, 12.0, -1.0, 0.1) == 0.0  # a_ref not towards v_ref: hold


def test_baseline_stops_at_a_red_light_before_the_line(make_one_light: ScenarioFactory) -> None:
    scen = make_one_light([("red", 60.0)], duration_s=60.0)
    run = run_vehicle(scen, BaselineDriver(), scen.vehicles[0], RunConfig())
    s, a = run.array("s_m"), run.array("a_mps2")
    assert s.max() < 150.0  # the front never passes the stop line
    assert s[-1] == pytest.approx(149.0, abs=0.1)  # stops stop_gap_m (1 m) before it
    assert run.array("v_mps")[-1] == 0.0
    assert [st.signal_id for st in run.stops] == ["TL"]
    assert a.min() >= -scen.vehicle_model.d_comfort_mps2 - 1e-9  # a comfortable stop
    assert not run.crossings and not run.reached_end


def test_baseline_drives_off_at_green_back_to_its_speed(make_one_light: ScenarioFactory) -> None:
    scen = make_one_light([("red", 30.0), ("green", 70.0)], duration_s=100.0)
    run = run_vehicle(scen, BaselineDriver(), scen.vehicles[0], RunConfig())
    assert len(run.stops) == 1
    assert [(c.signal_id, c.colour) for c in run.crossings] == [("TL", "green")]
    assert run.crossings[0].t_s > 30.0
    assert run.reached_end
    assert run.array("v_mps")[-1] == pytest.approx(10.0, abs=0.05)
    assert run.array("v_mps").max() <= 10.0 + 1e-9


def test_baseline_keeps_its_speed_through_a_green(make_one_light: ScenarioFactory) -> None:
    scen = make_one_light([("green", 60.0), ("red", 40.0)], duration_s=100.0)
    run = run_vehicle(scen, BaselineDriver(), scen.vehicles[0], RunConfig())
    assert not run.stops and run.reached_end
    assert np.allclose(run.array("v_mps"), 10.0)
    assert run.end_time_s == pytest.approx(40.0, abs=1e-6)


def _logic(scen: Scenario) -> LightLogic:
    fmap = FrictionMap(scen)
    ctx = DriverContext(
        scenario=scen,
        vehicle=scen.vehicles[0],
        model=scen.vehicle_model,
        road=road_from_scenario(scen),
        signals=controllers_from_scenario(scen),
        friction=fmap,
        friction_profile=fmap.to_profile(),
        dt_s=0.1,
        rng=np.random.default_rng(0),
    )
    return LightLogic(ctx)


def test_dilemma_zone(make_one_light: ScenarioFactory) -> None:
    """15 m/s, 20 m before the line: stopping needs 5.9 m/s² (> 2.5), arrival in 1.33 s."""
    logic = _logic(make_one_light([("green", 10.0), ("red", 50.0)]))
    light = logic.signals[0]
    b = logic.braking_limit(130.0, 150.0)
    t_arr = logic.predicted_arrival_s(20.0, 15.0, 15.0)
    # Green ends at 10 s. At t = 8.6 the vehicle clears it at 9.93 s: too close for the
    # 1 s margin, too late to stop comfortably, but before the red: it goes.
    assert not logic.must_stop(light, 8.6, arrival_in_s=t_arr, v_mps=15.0, gap_m=20.0, b_mps2=b)
    # At t = 8.7 it would cross at 10.03 s, on red: it must stop, however hard.
    assert logic.must_stop(light, 8.7, arrival_in_s=t_arr, v_mps=15.0, gap_m=20.0, b_mps2=b)
    # Far away with the same timing it simply stops.
    t_far = logic.predicted_arrival_s(100.0, 15.0, 15.0)
    assert logic.must_stop(light, 4.0, arrival_in_s=t_far, v_mps=15.0, gap_m=100.0, b_mps2=b)
    # Slippery road: the comfortable deceleration drops to 0.8·μ·g.
    slippery = _logic(make_one_light([("green", 10.0), ("red", 50.0)], mu=0.2))
    assert slippery.braking_limit(0.0, 150.0) == pytest.approx(0.8 * 0.2 * 9.81)


class LyingDriver:
    """An advised driver whose advice always claims to pass TL on green at the limit."""

    name = "liar"
    advised = True

    def reset(self, ctx: DriverContext) -> None:
        self.follower = AdviceFollower(ctx)

    def advise(self, sample: EdgeSample) -> Advice:
        return Advice(sample.t_s, "green", "ok", 50 / 3.6, 1.0, targets=("TL",))

    def command(self, obs: Observation) -> Command:
        return self.follower.command(obs)


def test_guard_overrides_a_defective_advice(make_one_light: ScenarioFactory) -> None:
    scen = make_one_light([("red", 60.0), ("green", 40.0)], duration_s=100.0)
    run = run_vehicle(scen, LyingDriver(), scen.vehicles[0], RunConfig())
    assert [(c.signal_id, c.colour) for c in run.crossings] == [("TL", "green")]
    assert run.crossings[0].t_s >= 60.0
    assert [sid for _, sid in run.guard_interventions] == ["TL"]  # counted once
    assert [st.signal_id for st in run.stops] == ["TL"]
    # The guard acts at the last comfortable moment and brakes within the comfort limit.
    assert run.array("a_mps2").min() >= -scen.vehicle_model.d_comfort_mps2 - 0.05
    assert run.array("s_m")[run.array("t_s") < 60.0].max() < 150.0
    assert run.array("v_mps").max() == pytest.approx(50 / 3.6)


def test_registry() -> None:
    assert {"baseline", "mtla"} <= set(DRIVERS)
    assert make_driver("baseline").name == "baseline"
    assert make_driver("mtla").advised
    with pytest.raises(DriverUnavailableError, match="no_such_module"):
        lazy("simulator.drivers.no_such_module:X")()
    with pytest.raises(KeyError):
        make_driver("nobody")
