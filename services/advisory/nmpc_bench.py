"""`tla bench nmpc`: speed and safety of the optimal MTLA in closed loop (issue 5).

Two receding-horizon runs, each decision timed on its own (`NmpcResult.solve_ms`: the whole
decision — state constraints, solve, trajectory check — with `time.perf_counter`):

- **paper road**: `scenarios/paper-corridor-4tl.json`, ego from s = 0 at 40 km/h; every 0.1 s the
  non-optimal MTLA decides (`advise_mtla`, the corridor from the fixed-time controllers), the
  NMPC optimises its reference, the first control (the next node's acceleration) is applied to
  the simulator's plant (`simulator.vehicle.Longitudinal`), until the road end;
- **stress**: a red light ahead and a reference that would run it (v_ref = the 50 km/h limit,
  a_ref = 0, no MTLA plan), from several distances and speeds, so that the stop-line bound
  binds hard: the vehicle must stop at the line, wait, and go at green.

`failures` counts decisions that fell back (solver failed or check failed; the deadline is not
applied here, the wall time is what is measured); `stop_line_violations` counts stop lines the
plant's front crossed while the light was not green (unshrunk phases).

`baseline_p50_ms` times a straightforward formulation on (a subsample of) the same decisions:
the same OCP written with CasADi's `Opti` stack (absolute positions, an infinite bound as
±`BIG_M`), every parameter set with `set_value` each step, solved by IPOPT from Opti's default
initial guess; `speedup` = baseline_p50_ms / p50_ms. `baseline_warm_p50_ms` is the same with
the previous decision's trajectory as `set_initial` (`speedup_vs_warm`). With `--alternatives`
the same closed loops also run with the parametric `nlpsol` and IPOPT with a full (primal-dual,
shifted) warm start.
"""

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import click
import numpy as np

from scenarios import PAPER_CORRIDOR
from services.advisory.mtla import Corridor, MtlaResult, advise_mtla
from services.advisory.nmpc import NmpcAdvisor, NmpcParams, NmpcResult
from services.advisory.nmpc_constraints import PositionBounds
from services.common.signal_timing import signal_state_from_plan
from services.contract.models import FixedTimePlan, PlanPhase, SignalState
from services.contract.scenario import KMH, Scenario, VehicleModel, load_scenario
from services.geometry import road_from_scenario
from simulator.signals import controllers_from_scenario
from simulator.vehicle import Longitudinal, VehicleState

DT_S = 0.1
BIG_M = 1e6
"""stands for an infinite position bound in the Opti baseline (a parameter cannot be inf), m"""


@dataclass
class Decision:
    """One recorded decision: its inputs (for the baseline) and what it cost."""

    x0: tuple[float, float, float]
    v_ref: np.ndarray
    a_ref: np.ndarray
    bounds: PositionBounds
    mu: float
    guess: np.ndarray | None
    ms: float
    success: bool


@dataclass
class CaseRun:
    """Result of one closed loop."""

    name: str
    decisions: list[Decision] = field(default_factory=list)
    violations: int = 0
    stops: int = 0
    end_s_m: float = 0.0


def _record(
    res: NmpcResult, inputs: tuple[np.ndarray, np.ndarray, float], previous: NmpcResult | None
) -> Decision:
    """The decision `res` with its inputs (v_ref, a_ref, mu) and the previous trajectory."""
    if res.bounds is None:
        raise ValueError("an NmpcResult from NmpcAdvisor always carries its bounds")
    guess = None
    if previous is not None and previous.success:
        guess = np.stack((previous.s, previous.v, previous.a))
    x0 = (float(res.s[0]), float(res.v[0]), float(res.a[0]))
    v_ref, a_ref, mu = inputs
    return Decision(x0, v_ref, a_ref, res.bounds, mu, guess, res.solve_ms, res.success)


def _crossed_on_red(
    s_before: float, s_after: float, t_s: float, lines: list[tuple[float, Any]]
) -> int:
    """Stop lines crossed during the step from `t_s` while not green (colour at step end)."""
    count = 0
    for s_line, colour_at in lines:
        if s_before < s_line <= s_after and colour_at(t_s + DT_S) != "green":
            count += 1
    return count


def run_paper_road(advisor: NmpcAdvisor, scenario: Scenario) -> CaseRun:
    """The paper road in closed loop: MTLA -> NMPC -> plant (see module doc)."""
    road = road_from_scenario(scenario)
    controllers = controllers_from_scenario(scenario)
    plant = Longitudinal(scenario.vehicle_model)
    lines = [(c.s_m, c.colour_at) for c in controllers]
    veh = scenario.vehicles[0]
    state = VehicleState(veh.start_time_s, veh.start_s_m, veh.v0_kmh * KMH)
    a = 0.0
    out = CaseRun("paper_road")
    previous: MtlaResult | None = None
    last: NmpcResult | None = None
    advisor.forget("bench")
    steps = math.ceil(scenario.duration_s / DT_S)
    moving = True
    for _ in range(steps):
        t, s, v = state.t_s, state.s_m, state.v_mps
        states = [c.signal_state(t) for c in controllers]
        corridor = Corridor.from_map(road, states)
        mtla = advise_mtla(corridor, s, v, t, previous=previous)
        previous = mtla
        mu = scenario.mu_at(s)
        v_ref, a_ref = mtla.reference(advisor.params.horizon_s, DT_S)
        res = advisor.advise(
            "bench",
            mtla=mtla,
            signals=states,
            s_m=s,
            v_mps=v,
            a_mps2=a,
            t_s=t,
            model=scenario.vehicle_model,
            mu=mu,
        )
        out.decisions.append(_record(res, (v_ref, a_ref, mu), last))
        last = res
        cmd = res.a_next if res.success else float(a_ref[0])
        step = plant.step(state, cmd, DT_S, mu)
        out.violations += _crossed_on_red(s, step.state.s_m, t, lines)
        if moving and step.state.v_mps < 0.1:
            out.stops += 1
        moving = step.state.v_mps >= 0.1
        state, a = step.state, step.a_mps2
        if state.s_m >= road.length_m:
            break
    out.end_s_m = state.s_m
    return out


STRESS_CASES: tuple[tuple[float, float, float], ...] = (
    (150.0, 50.0 * KMH, 22.0),
    (80.0, 50.0 * KMH, 15.0),
    (60.0, 40.0 * KMH, 12.0),
    (45.0, 30.0 * KMH, 18.0),
)
"""(distance to the stop line m, initial speed m/s, red duration s) of the stress runs; the
light is red from t = 0 and then green for 30 s."""


def run_stress(
    advisor: NmpcAdvisor,
    model: VehicleModel,
    seconds: float = 40.0,
    cases: tuple[tuple[float, float, float], ...] = STRESS_CASES,
) -> CaseRun:
    """A red light and a reference that runs it (see module doc), from each of `cases`."""
    plant = Longitudinal(model)
    out = CaseRun("stress")
    n = advisor.params.n_intervals
    limit = 50.0 * KMH
    for k, (dist, v0, red_s) in enumerate(cases):
        plan = FixedTimePlan(
            cycle_s=red_s + 30.0,
            offset_s=0.0,
            phases=[
                PlanPhase(state="red", duration_s=red_s),
                PlanPhase(state="green", duration_s=30.0),
            ],
        )
        s_line = dist

        def colour(t: float, red_s: float = red_s, cycle: float = red_s + 30.0) -> str:
            return "red" if (t % cycle) < red_s else "green"

        vid = f"stress-{k}"
        advisor.forget(vid)
        state = VehicleState(0.0, 0.0, v0)
        a = 0.0
        last: NmpcResult | None = None
        v_ref = np.full(n + 1, limit)
        a_ref = np.zeros(n + 1)
        for _ in range(round(seconds / DT_S)):
            t, s, v = state.t_s, state.s_m, state.v_mps
            sig: SignalState = signal_state_from_plan("TL", "stress", s_line, plan, t)
            res = advisor.advise(
                vid,
                mtla=None,
                signals=[sig],
                s_m=s,
                v_mps=v,
                a_mps2=a,
                t_s=t,
                model=model,
                v_ref=v_ref,
                a_ref=a_ref,
            )
            out.decisions.append(_record(res, (v_ref, a_ref, 0.9), last))
            last = res
            cmd = res.a_next if res.success else 0.0
            step = plant.step(state, cmd, DT_S, 0.9)
            out.violations += _crossed_on_red(s, step.state.s_m, t, [(s_line, colour)])
            state, a = step.state, step.a_mps2
        out.end_s_m = max(out.end_s_m, state.s_m)
    return out


class OptiBaseline:
    """The straightforward formulation: the same OCP with `casadi.Opti` and IPOPT."""

    def __init__(self, params: NmpcParams, model: VehicleModel) -> None:
        n, dt = params.n_intervals, params.dt_s
        opti = ca.Opti()
        x = opti.variable(3, n + 1)
        u = opti.variable(1, n)
        self.x0 = opti.parameter(3)
        self.v_ref = opti.parameter(1, n + 1)
        self.a_ref = opti.parameter(1, n + 1)
        self.s_min = opti.parameter(1, n + 1)
        self.s_max = opti.parameter(1, n + 1)
        self.f_lo = opti.parameter()
        self.f_hi = opti.parameter()
        m = model.mass_kg
        k_drag = 0.5 * model.air_density_kgpm3 * model.frontal_area_m2 * model.drag_coefficient
        f_roll = m * 9.81 * model.rolling_resistance
        s, v, acc = x[0, :], x[1, :], x[2, :]
        opti.minimize(
            dt * params.w_v * ca.sumsqr(v - self.v_ref)
            + dt * params.w_a * ca.sumsqr(acc - self.a_ref)
            + dt * params.w_j * ca.sumsqr(u)
        )
        opti.subject_to(x[:, 0] == self.x0)
        for k in range(n):
            j = u[0, k]
            opti.subject_to(s[k + 1] == s[k] + v[k] * dt + acc[k] * dt**2 / 2 + j * dt**3 / 6)
            opti.subject_to(v[k + 1] == v[k] + acc[k] * dt + j * dt**2 / 2)
            opti.subject_to(acc[k + 1] == acc[k] + j * dt)
        force = m * acc[1:] + k_drag * v[1:] ** 2 + f_roll
        opti.subject_to(opti.bounded(self.f_lo, force, self.f_hi))
        opti.subject_to(opti.bounded(self.s_min[1:], s[1:], self.s_max[1:]))
        opti.subject_to(v[1:] >= 0)
        opti.subject_to(acc[1:] <= model.a_max_mps2)
        opti.subject_to(opti.bounded(-model.jerk_max_mps3, u, model.jerk_max_mps3))
        opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
        self.opti, self.x, self.u = opti, x, u
        self.model = model

    def solve(self, d: Decision, warm: bool) -> tuple[float, bool]:
        """Set the values of one decision (`warm`: and its initial guess), solve;
        (wall ms, success)."""
        opti = self.opti
        grip = d.mu * self.model.mass_kg * 9.81
        start = time.perf_counter()
        opti.set_value(self.x0, d.x0)
        opti.set_value(self.v_ref, d.v_ref)
        opti.set_value(self.a_ref, d.a_ref)
        opti.set_value(self.s_min, np.maximum(d.bounds.s_min, -BIG_M))
        opti.set_value(self.s_max, np.minimum(d.bounds.s_max, BIG_M))
        opti.set_value(self.f_lo, max(self.model.f_min_n, -grip))
        opti.set_value(self.f_hi, min(self.model.f_max_n, grip))
        if warm and d.guess is not None:
            opti.set_initial(self.x, d.guess)
        try:
            opti.solve()
            ok = True
        except RuntimeError:
            ok = False
        return (time.perf_counter() - start) * 1e3, ok


def _percentiles(ms: list[float]) -> dict[str, float | None]:
    if not ms:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None}
    arr = np.asarray(ms)
    return {
        "p50_ms": round(float(np.median(arr)), 3),
        "p99_ms": round(float(np.percentile(arr, 99)), 3),
        "max_ms": round(float(arr.max()), 3),
    }


def _summary(runs: list[CaseRun]) -> dict[str, Any]:
    ms = [d.ms for r in runs for d in r.decisions]
    out: dict[str, Any] = _percentiles(ms)
    out["decisions"] = len(ms)
    out["failures"] = sum(not d.success for r in runs for d in r.decisions)
    out["stop_line_violations"] = sum(r.violations for r in runs)
    return out


def run_nmpc_bench(
    *, baseline_every: int = 5, alternatives: bool = False, solver: str = "fatrop"
) -> dict[str, Any]:
    """Run both closed loops (and the baseline, and optionally ipopt); the JSON object."""
    scenario = load_scenario(PAPER_CORRIDOR)
    model = scenario.vehicle_model
    params = NmpcParams(solver="ipopt" if solver == "ipopt" else "fatrop", deadline_ms=1e9)
    t0 = time.perf_counter()
    advisor = NmpcAdvisor(params)
    build_ms = (time.perf_counter() - t0) * 1e3
    runs = [run_paper_road(advisor, scenario), run_stress(advisor, model)]
    result = _summary(runs)
    result["cases"] = {
        r.name: _summary([r]) | {"stops": r.stops} if r.name == "paper_road" else _summary([r])
        for r in runs
    }
    result["solver"] = params.solver
    result["build_ms"] = round(build_ms, 1)
    baseline = OptiBaseline(params, model)
    sample = [d for r in runs for d in r.decisions][::baseline_every]
    p50 = result["p50_ms"]
    for key, warm in (("baseline", False), ("baseline_warm", True)):
        timed = [baseline.solve(d, warm) for d in sample]
        base_p50 = _percentiles([ms for ms, ok in timed if ok])["p50_ms"]
        result[f"{key}_p50_ms"] = base_p50
        result[f"{key}_failures"] = sum(not ok for _, ok in timed)
        speed = round(base_p50 / p50, 1) if p50 and base_p50 else None
        result["speedup" if key == "baseline" else "speedup_vs_warm"] = speed
    result["baseline_decisions"] = len(sample)
    if alternatives:
        alt = NmpcAdvisor(NmpcParams(solver="ipopt", deadline_ms=1e9))
        alt_runs = [run_paper_road(alt, scenario), run_stress(alt, model)]
        result["alternatives"] = {"ipopt_nlpsol_full_warm_start": _summary(alt_runs)}
    return result


@click.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option(
    "--baseline-every",
    type=click.IntRange(min=1),
    default=5,
    show_default=True,
    help="Time the Opti baseline on every n-th decision.",
)
@click.option("--alternatives", is_flag=True, help="Also run the closed loops with ipopt.")
@click.option(
    "--solver", type=click.Choice(["fatrop", "ipopt"]), default="fatrop", show_default=True
)
def nmpc(as_json: bool, baseline_every: int, alternatives: bool, solver: str) -> None:
    """Benchmark the optimal MTLA (NMPC) in closed loop: paper road and a red-light stress."""
    result = run_nmpc_bench(baseline_every=baseline_every, alternatives=alternatives, solver=solver)
    if as_json:
        click.echo(json.dumps(result))
    else:
        click.echo(
            f"nmpc ({result['solver']}): p50 {result['p50_ms']} ms, p99 {result['p99_ms']} ms, "
            f"max {result['max_ms']} ms over {result['decisions']} decisions; failures "
            f"{result['failures']}, stop-line violations {result['stop_line_violations']}; "
            f"Opti+IPOPT baseline p50 {result['baseline_p50_ms']} ms (speedup "
            f"{result['speedup']})"
        )
