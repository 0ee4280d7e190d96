"""The optimal MTLA: OCP of eq. ProbFormulation solved with a real fatrop solver (built once).

Every returned trajectory is checked here against every constraint with an independent
integration (never trusting the solver nor the library's own check); the fallback is exercised
with real failures (no iterations allowed, an impossible bound, a deadline no solve can meet).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.advisory.mtla import advise_mtla
from services.advisory.nmpc import NmpcAdvisor, NmpcParams, NmpcResult, _warning_from
from services.advisory.nmpc_bench import run_stress
from services.advisory.nmpc_constraints import PositionBounds
from services.advisory.nmpc_ocp import NmpcSolver, VehicleNumbers
from services.advisory.nmpc_reach import stop_witness
from services.common.signal_timing import signal_state_from_plan
from services.contract import Advisory, FixedTimePlan, PlanPhase, Reason, SignalState
from services.contract.scenario import KMH, VehicleModel

MODEL = VehicleModel()
N = 60
DT = 0.1
G = 9.81


@pytest.fixture(scope="module")
def advisor() -> NmpcAdvisor:
    """One solver for the module (build once, solve many)."""
    return NmpcAdvisor(NmpcParams(deadline_ms=1e4))


def light(s_m: float, phases: list[tuple[str, float]], t: float = 0.0, offset: float = 0.0):  # type: ignore[no-untyped-def]
    plan = FixedTimePlan(
        cycle_s=sum(d for _, d in phases),
        offset_s=offset,
        phases=[PlanPhase(state=c, duration_s=d) for c, d in phases],  # type: ignore[arg-type]
    )
    return signal_state_from_plan("TL", "r", s_m, plan, t)


def assert_feasible(res: NmpcResult, model: VehicleModel = MODEL, mu: float = 0.9) -> None:
    """Every constraint of the OCP, recomputed independently from the jerks."""
    assert res.success, res.failure
    assert res.bounds is not None
    s, v, a = res.s[0], res.v[0], res.a[0]
    for k, j in enumerate(res.j):
        assert -model.jerk_max_mps3 - 1e-6 <= j <= model.jerk_max_mps3 + 1e-6
        s, v, a = (
            s + v * DT + a * DT**2 / 2 + j * DT**3 / 6,
            v + a * DT + j * DT**2 / 2,
            a + j * DT,
        )
        assert (res.s[k + 1], res.v[k + 1], res.a[k + 1]) == pytest.approx((s, v, a), abs=1e-6)
    drag = 0.5 * model.air_density_kgpm3 * model.frontal_area_m2 * model.drag_coefficient
    grip = mu * model.mass_kg * G
    f_lo, f_hi = max(model.f_min_n, -grip), min(model.f_max_n, grip)
    force = (
        model.mass_kg * res.a[1:]
        + drag * res.v[1:] ** 2
        + model.mass_kg * G * model.rolling_resistance
    )
    assert np.all(force >= f_lo - 0.5) and np.all(force <= f_hi + 0.5)
    assert np.all(res.v[1:] >= -1e-6)
    assert np.all(res.a[1:] <= model.a_max_mps2 + 1e-6)
    assert np.all(res.s[1:] <= res.bounds.s_max[1:] + 1e-4)
    assert np.all(res.s[1:] >= res.bounds.s_min[1:] - 1e-4)


def test_cruising_at_the_reference_needs_no_change(advisor: NmpcAdvisor) -> None:
    res = advisor.advise(
        "cruise", mtla=None, signals=[], s_m=100.0, v_mps=12.0, a_mps2=0.0, t_s=5.0
    )
    assert_feasible(res)
    assert np.allclose(res.v, 12.0, atol=1e-3) and np.allclose(res.a, 0.0, atol=1e-3)
    assert res.warning == "none" and res.reason == Reason.OK.value
    assert res.t_s == 5.0 and res.s[0] == 100.0 and len(res.v) == N + 1


def test_a_red_light_is_never_crossed_and_the_vehicle_waits_at_it(advisor: NmpcAdvisor) -> None:
    """Closed loop against a reference that runs the red (the stress case of the bench)."""
    run = run_stress(advisor, MODEL, seconds=30.0, cases=((80.0, 50 * KMH, 15.0),))
    assert run.violations == 0
    assert all(d.success for d in run.decisions)
    waiting = [d for d in run.decisions if 14.0 <= d.bounds.t_s[0] <= 16.0]
    assert waiting and all(d.x0[0] <= 80.0 + 1e-6 for d in waiting)
    assert run.end_s_m > 150.0  # it went on at green


def test_the_reference_profile_is_smoothed_within_the_jerk_bound(advisor: NmpcAdvisor) -> None:
    v_ref = np.minimum(10.0 + 1.5 * DT * np.arange(N + 1), 13.0)
    a_ref = np.where(v_ref < 13.0, 1.5, 0.0)
    res = advisor.advise(
        "smooth",
        mtla=None,
        signals=[],
        s_m=0.0,
        v_mps=10.0,
        a_mps2=0.0,
        t_s=0.0,
        v_ref=v_ref,
        a_ref=a_ref,
    )
    assert_feasible(res)
    assert res.a[1] < 0.25  # the step to 1.5 m/s² is ramped, not taken at once
    assert res.v[-1] == pytest.approx(13.0, abs=0.5)
    assert res.warning == "green"


def test_an_unavoidable_red_is_relaxed_to_the_fastest_stop(advisor: NmpcAdvisor) -> None:
    red = light(20.0, [("red", 60.0), ("green", 30.0)])
    res = advisor.advise("late", mtla=None, signals=[red], s_m=0.0, v_mps=14.0, a_mps2=0.0, t_s=0.0)
    assert_feasible(res)
    assert res.relaxed and res.bounds is not None and res.bounds.relaxed
    stop = stop_witness(14.0, 0.0, advisor.numbers(MODEL).limits(0.9, 30.0), DT, N)
    assert stop is not None
    assert res.s[-1] <= stop.s[-1] + 0.05  # stops as early as physics allows
    assert res.warning == "red"


@settings(max_examples=40, deadline=None)
@given(
    case=st.tuples(
        st.floats(0.0, 1000.0),  # s0
        st.floats(0.0, 16.0),  # v0
        st.floats(-4.0, 2.5),  # a0
        st.floats(0.0, 16.0),  # reference speed
        st.floats(0.5, 150.0),  # gap to the stop line
        st.sampled_from(["green", "red"]),  # colour now
        st.floats(0.5, 20.0),  # time left in it
        st.floats(0.2, 1.0),  # mu
    )
)
def test_every_returned_trajectory_satisfies_every_constraint(
    advisor: NmpcAdvisor, case: tuple[float, float, float, float, float, str, float, float]
) -> None:
    s0, v0, a0, v_target, gap, colour, left, mu = case
    other = "red" if colour == "green" else "green"
    sig = light(s0 + gap, [(colour, left), (other, 30.0)], t=10.0, offset=10.0)
    advisor.forget("prop")
    res = advisor.advise(
        "prop",
        mtla=None,
        signals=[sig],
        s_m=s0,
        v_mps=v0,
        a_mps2=a0,
        t_s=10.0,
        mu=mu,
        v_ref=np.full(N + 1, v_target),
        a_ref=np.zeros(N + 1),
    )
    assert_feasible(res, mu=mu)


def test_warm_starts_are_per_vehicle(advisor: NmpcAdvisor) -> None:
    """Two vehicles interleaved get exactly what each gets alone."""
    fresh = NmpcAdvisor(NmpcParams(deadline_ms=1e4))
    red = light(90.0, [("red", 20.0), ("green", 30.0)])
    start = {"A": (0.0, 13.0), "B": (40.0, 8.0)}

    def step(adv: NmpcAdvisor, vid: str, k: int) -> np.ndarray:
        s0, v = start[vid]
        res = adv.advise(
            vid, mtla=None, signals=[red], s_m=s0 + k * v * DT, v_mps=v, a_mps2=0.0, t_s=k * DT
        )
        return res.a

    for vid in start:
        advisor.forget(vid)
    interleaved: dict[str, list[np.ndarray]] = {vid: [] for vid in start}
    for k in range(8):
        for vid in start:
            interleaved[vid].append(step(advisor, vid, k))
    for vid in start:
        alone = [step(fresh, vid, k) for k in range(8)]
        for x, y in zip(interleaved[vid], alone, strict=True):
            assert np.allclose(x, y, atol=1e-9)
    assert set(advisor.vehicles()) >= {"A", "B"}
    advisor.forget("A")
    assert "A" not in advisor.vehicles()


def test_the_solver_failing_falls_back_to_the_reference() -> None:
    """No iteration allowed: a real solver failure, the MTLA reference and reason."""
    starved = NmpcAdvisor(NmpcParams(max_iter=0, deadline_ms=1e4))
    v_ref = np.linspace(10.0, 12.0, N + 1)
    a_ref = np.full(N + 1, 0.2)
    res = starved.advise(
        "v",
        mtla=None,
        signals=[],
        s_m=0.0,
        v_mps=10.0,
        a_mps2=0.5,
        t_s=0.0,
        v_ref=v_ref,
        a_ref=a_ref,
    )
    assert not res.success and res.reason == Reason.SOLVER_FAILED.value
    assert "solver status" in res.failure
    assert np.array_equal(res.v, v_ref) and np.array_equal(res.a, a_ref)
    assert starved.vehicles() == []
    adv = res.to_advisory("v", 0.0)
    assert adv.reason == "solver-failed" and adv.profile is not None


def test_a_decision_over_its_deadline_falls_back() -> None:
    hurried = NmpcAdvisor(NmpcParams(deadline_ms=1e-6))
    res = hurried.advise("v", mtla=None, signals=[], s_m=0.0, v_mps=10.0, a_mps2=0.0, t_s=0.0)
    assert not res.success and res.reason == Reason.DEADLINE.value
    assert "deadline" in res.failure


def test_an_impossible_bound_makes_the_solver_report_failure(advisor: NmpcAdvisor) -> None:
    """Bypassing the generator's relaxation: 100 m in 0.1 s cannot be met."""
    solver: NmpcSolver = advisor.solver
    t = np.arange(N + 1) * DT
    s_min = np.full(N + 1, -np.inf)
    s_min[1:] = 100.0
    bounds = PositionBounds(t, s_min, np.full(N + 1, np.inf), ())
    w0 = np.zeros(solver.nw)
    out = solver.solve(
        x0=(0.0, 5.0, 0.0),
        v_ref=np.full(N + 1, 5.0),
        a_ref=np.zeros(N + 1),
        bounds=bounds,
        veh=VehicleNumbers.from_model(MODEL),
        mu=0.9,
        w0=w0,
    )
    assert not out.success


def test_a_measured_deceleration_near_rest_is_projected(advisor: NmpcAdvisor) -> None:
    res = advisor.advise("slow", mtla=None, signals=[], s_m=0.0, v_mps=0.3, a_mps2=-5.0, t_s=0.0)
    assert_feasible(res)
    assert -5.0 < res.a[0] < 0.0


def test_bad_inputs_are_refused(advisor: NmpcAdvisor) -> None:
    kw = {"mtla": None, "signals": [], "s_m": 0.0, "v_mps": 5.0, "a_mps2": 0.0, "t_s": 0.0}
    for bad, match in (
        ({"v_mps": -1.0}, "v_mps"),
        ({"s_m": math.nan}, "finite"),
        ({"mu": 2.0}, "mu"),
        ({"v_ref": np.zeros(10), "a_ref": np.zeros(10)}, "61 values"),
        ({"t_s": math.inf}, "t_s"),
    ):
        with pytest.raises(ValueError, match=match):
            advisor.advise("bad", **(kw | bad))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="multiple"):
        NmpcParams(horizon_s=6.05)
    with pytest.raises(ValueError, match="w_j"):
        NmpcParams(w_j=0.0)


def test_warning_from_the_planned_speed_change_with_hysteresis() -> None:
    p = NmpcParams()
    up = np.linspace(10.0, 10.5, N + 1)
    little = np.linspace(10.0, 10.2, N + 1)
    down = np.linspace(10.0, 9.5, N + 1)
    flat = np.full(N + 1, 10.0)
    assert _warning_from(up, p, "none") == "green"
    assert _warning_from(down, p, "none") == "red"
    assert _warning_from(little, p, "none") == "none"
    assert _warning_from(little, p, "green") == "green"  # stays on above half the band
    assert _warning_from(flat, p, "green") == "none"
    assert _warning_from(2 * flat[0] - little, p, "red") == "red"


def test_the_advisory_carries_the_mtla_plan_and_the_optimal_profile(
    advisor: NmpcAdvisor,
    kit,  # type: ignore[no-untyped-def]
) -> None:
    corridor = kit.single(300.0, green_s=40.0, red_s=35.0, offset_s=0.0)
    mtla = advise_mtla(corridor, 0.0, 40 * KMH, 0.0)
    res = advisor.advise(
        "ego", mtla=mtla, signals=corridor.signals, s_m=0.0, v_mps=40 * KMH, a_mps2=0.0, t_s=0.0
    )
    assert_feasible(res)
    adv = res.to_advisory("ego", 0.0, road_id="corridor")
    assert isinstance(adv, Advisory) and adv.mode == "nmpc"
    Advisory.model_validate(adv.model_dump())
    assert adv.profile is not None and adv.profile.dt_s == DT and len(adv.profile.v_mps) == N + 1
    assert adv.profile.a_mps2 == pytest.approx(list(res.a))
    assert adv.targets == mtla.to_advisory("ego", 0.0, 0.0).targets
    assert adv.n_green == mtla.n_green and adv.reason == mtla.reason
    assert adv.a_ref_mps2 == pytest.approx(res.a[1]) and adv.road_id == "corridor"
    assert adv.compute_ms == pytest.approx(res.solve_ms)


def test_an_inactive_mtla_gives_no_warning(advisor: NmpcAdvisor, kit) -> None:  # type: ignore[no-untyped-def]
    corridor = kit.single(1400.0, green_s=40.0, red_s=35.0)
    mtla = advise_mtla(corridor, 0.0, 8.0, 0.0)  # 1400 m away: beyond the 500 m horizon
    assert not mtla.active
    res = advisor.advise(
        "far",
        mtla=mtla,
        signals=corridor.signals,
        s_m=0.0,
        v_mps=8.0,
        a_mps2=0.0,
        t_s=0.0,
        v_ref=np.full(N + 1, 12.0),
        a_ref=np.zeros(N + 1),
    )
    assert res.success and res.warning == "none" and res.reason == mtla.reason


def test_ipopt_with_a_full_warm_start_finds_the_same_optimum(advisor: NmpcAdvisor) -> None:
    other = NmpcAdvisor(NmpcParams(solver="ipopt", deadline_ms=1e4))
    red: SignalState = light(60.0, [("red", 20.0), ("green", 30.0)])
    kw = {"mtla": None, "signals": [red], "v_mps": 12.0, "a_mps2": 0.0}
    advisor.forget("cmp")
    for k in range(3):
        a = advisor.advise("cmp", s_m=1.2 * k, t_s=k * DT, **kw)  # type: ignore[arg-type]
        b = other.advise("cmp", s_m=1.2 * k, t_s=k * DT, **kw)  # type: ignore[arg-type]
        assert_feasible(b)
        assert np.allclose(a.v, b.v, atol=2e-3) and np.allclose(a.s, b.s, atol=2e-2)
