"""The `nmpc` driver (optimal MTLA) on the paper's road and on a light that turns red.

Issue 5's expectations on `scenarios/paper-corridor-4tl.json`, measured against the `mtla`
driver in the same run: no stop, no red crossing, energy at most 2 % above mtla's, RMS jerk at
most half of mtla's, a lower maximum |jerk|, and a continuous acceleration (every step's change
within the jerk bound).
"""

import numpy as np
import pytest

from services.contract.scenario import Scenario, load_scenario
from simulator.drivers import DRIVERS, make_driver
from simulator.drivers.nmpc import NmpcDriver, predicted_crossing_s
from simulator.metrics import vehicle_summary
from simulator.runner import RunConfig, run_vehicle


@pytest.fixture(scope="module")
def paper_runs(paper_scenario_path) -> dict[str, dict]:  # type: ignore[no-untyped-def]
    scenario: Scenario = load_scenario(paper_scenario_path)
    config = RunConfig()
    out = {}
    for name in ("mtla", "nmpc"):
        run = run_vehicle(scenario, make_driver(name), scenario.vehicles[0], config)
        out[name] = vehicle_summary(run, config.dt_s) | {"_run": run}
    return out


def test_nmpc_is_registered() -> None:
    assert "nmpc" in DRIVERS and isinstance(make_driver("nmpc"), NmpcDriver)


def test_paper_road_no_stop_no_red_crossing(paper_runs) -> None:  # type: ignore[no-untyped-def]
    nmpc = paper_runs["nmpc"]
    assert nmpc["reached_end"] and nmpc["stops"] == 0
    assert nmpc["red_crossings"] == 0 and nmpc["yellow_crossings"] == 0
    assert nmpc["guard_interventions"] == 0


def test_paper_road_comfort_and_energy_against_mtla(paper_runs) -> None:  # type: ignore[no-untyped-def]
    nmpc, mtla = paper_runs["nmpc"], paper_runs["mtla"]
    assert nmpc["energy_kwh_per_100km"] <= 1.02 * mtla["energy_kwh_per_100km"]
    assert nmpc["rms_jerk_mps3"] <= 0.5 * mtla["rms_jerk_mps3"]
    assert nmpc["max_abs_jerk_mps3"] < mtla["max_abs_jerk_mps3"]


def test_paper_road_acceleration_is_continuous(paper_runs, paper_scenario) -> None:  # type: ignore[no-untyped-def]
    run = paper_runs["nmpc"]["_run"]
    a = np.asarray(run.columns["a_mps2"], dtype=float)
    bound = paper_scenario.vehicle_model.jerk_max_mps3 * 0.1
    assert np.max(np.abs(np.diff(a))) <= bound + 1e-6


def test_a_light_turning_red_ahead_is_never_crossed_on_red(make_one_light) -> None:  # type: ignore[no-untyped-def]
    # 36 km/h, the light 150 m ahead is green for 12 s then red for 30 s: driving on would
    # reach it at 15 s, on red.
    scenario = make_one_light([("green", 12.0), ("red", 30.0)], duration_s=60.0)
    config = RunConfig()
    run = run_vehicle(scenario, NmpcDriver(), scenario.vehicles[0], config)
    summary = vehicle_summary(run, config.dt_s)
    assert summary["red_crossings"] == 0 and summary["yellow_crossings"] == 0
    assert summary["guard_interventions"] == 0
    crossing = [c for c in run.crossings if c.signal_id == "TL"]
    assert crossing and crossing[0].colour == "green" and crossing[0].t_s > 42.0


def test_predicted_crossing_interpolates_between_nodes() -> None:
    from services.advisory.nmpc import NmpcResult  # noqa: PLC0415

    s = np.array([0.0, 1.0, 2.0, 3.0])
    res = NmpcResult(
        t_s=10.0,
        dt_s=0.1,
        s=s,
        v=np.full(4, 10.0),
        a=np.zeros(4),
        j=np.zeros(3),
        success=True,
        reason="ok",
        solve_ms=0.1,
        warning="none",
    )
    assert predicted_crossing_s(res, 1.5) == pytest.approx(10.15)
    assert predicted_crossing_s(res, 0.0) == pytest.approx(10.0)
    assert predicted_crossing_s(res, 3.5) == np.inf
