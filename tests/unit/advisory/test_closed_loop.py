"""Closed loop at 10 Hz: a driver who follows the MTLA advice exactly (a = a_ref until v_ref,
then v_ref; no advice: keeps speed) never crosses a stop line on red or yellow; the warning
does not flicker under speed noise (hysteresis, issue (d))."""

import dataclasses
import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.advisory.mtla import Corridor, MtlaParams, MtlaResult, advise_mtla
from services.common.signal_timing import signal_state_from_plan
from services.contract import FixedTimePlan, LatLon, PlanPhase, Road, SignalRef, SpeedLimitSegment
from services.contract.scenario import KMH, Scenario
from services.geometry import road_from_scenario

DT = 0.1
DEFAULT = MtlaParams()


def colour(plan: FixedTimePlan, t: float) -> str:
    u = (t - plan.offset_s) % plan.cycle_s
    for ph in plan.phases:
        if u < ph.duration_s:
            return ph.state
        u -= ph.duration_s
    return plan.phases[-1].state


@dataclass
class Run:
    red_crossings: list[tuple[str, float]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    end_s: float = 0.0
    max_abs_a: float = 0.0

    @property
    def changes(self) -> int:
        return sum(1 for a, b in zip(self.warnings, self.warnings[1:], strict=False) if a != b)


def follow(  # noqa: PLR0917
    road: Road,
    plans: dict[str, tuple[float, FixedTimePlan]],
    s0: float,
    v0: float,
    t0: float,
    params: MtlaParams = DEFAULT,
    noise_mps: float = 0.0,
    seed: int = 0,
    t_max: float = 600.0,
) -> Run:
    """Drive past the last stop line following the advice; the map refreshes every 10 s."""
    rnd = random.Random(seed)
    build: Callable[[float], Corridor] = lambda t: Corridor.from_map(  # noqa: E731
        road, [signal_state_from_plan(i, road.road_id, s, p, t) for i, (s, p) in plans.items()]
    )
    s, v, t = s0, v0, t0
    corridor, built = build(t), t
    previous: MtlaResult | None = None
    run = Run()
    last_line = max(s_line for s_line, _ in plans.values())
    while s <= last_line and t < t0 + t_max:
        if t - built >= 10.0:
            corridor, built = build(t), t
        measured = max(0.0, v + rnd.gauss(0.0, noise_mps)) if noise_mps else v
        r = advise_mtla(corridor, s, measured, t, params, previous)
        previous = r
        run.warnings.append(r.warning)
        nv = v
        if r.v_ref_mps is not None and r.a_ref_mps2:
            a = r.a_ref_mps2
            nv = v + a * DT
            if (a > 0 and nv > r.v_ref_mps) or (a < 0 and nv < r.v_ref_mps):
                nv = r.v_ref_mps
        run.max_abs_a = max(run.max_abs_a, abs(nv - v) / DT)
        ns = s + 0.5 * (v + nv) * DT
        for sid, (s_line, plan) in plans.items():
            if s < s_line <= ns:
                t_cross = t + DT * (s_line - s) / (ns - s)
                if colour(plan, t_cross) != "green":
                    run.red_crossings.append((sid, round(t_cross, 2)))
        s, v, t = ns, max(nv, 0.0), t + DT
    run.end_s = s
    return run


def _paper_plans(scenario: Scenario) -> dict[str, tuple[float, FixedTimePlan]]:
    return {sig.id: (sig.s_m, sig.plan()) for sig in scenario.signals}


@pytest.mark.parametrize("v_kmh", [20.0, 35.0, 50.0])
@pytest.mark.parametrize("t0", [0.0, 20.0, 45.0, 65.0])
def test_paper_road_follower_never_crosses_on_red(
    paper_scenario: Scenario, v_kmh: float, t0: float
) -> None:
    run = follow(
        road_from_scenario(paper_scenario), _paper_plans(paper_scenario), 0.0, v_kmh * KMH, t0
    )
    assert run.red_crossings == []
    assert run.end_s > 1350.0  # and it gets through (no dead-lock at a stop line)
    assert run.max_abs_a <= 2.5 + 1e-9


@st.composite
def corridors(draw: st.DrawFn) -> tuple[Road, dict[str, tuple[float, FixedTimePlan]], float]:
    n = draw(st.integers(2, 6))
    pos = [700.0]
    for _ in range(n - 1):
        pos.append(pos[-1] + draw(st.floats(60.0, 500.0)))
    length = pos[-1] + 100.0
    limit = draw(st.floats(30.0, 70.0)) * KMH
    plans = {}
    for k, p in enumerate(pos):
        cycle = draw(st.floats(60.0, 120.0))
        green = draw(st.floats(10.0, cycle - 15.0))
        yellow = draw(st.sampled_from([0.0, 3.0]))
        phases = [("green", green), ("yellow", yellow), ("red", cycle - green - yellow)]
        plan = FixedTimePlan(
            cycle_s=cycle,
            offset_s=draw(st.floats(0.0, cycle)),
            phases=[PlanPhase(state=c, duration_s=d) for c, d in phases if d > 0],  # type: ignore[arg-type]
        )
        plans[f"TL{k + 1}"] = (p, plan)
    road = Road(
        road_id="corridor",
        length_m=length,
        origin=LatLon(lat=45.0, lon=9.0),
        polyline=[(45.0, 9.0), (45.0, 9.05)],
        speed_limit=[SpeedLimitSegment(from_m=0.0, to_m=length, limit_mps=limit)],
        min_speed_mps=min(draw(st.floats(0.0, 25.0)) * KMH, 0.8 * limit),
        signals=[SignalRef(signal_id=i, s_m=p) for i, (p, _) in plans.items()],
    )
    v0 = draw(st.floats(max(road.min_speed_mps, 2.0), limit))
    return road, plans, v0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=corridors(), t0=st.floats(0.0, 120.0))
def test_random_corridor_follower_never_crosses_on_red(
    case: tuple[Road, dict[str, tuple[float, FixedTimePlan]], float], t0: float
) -> None:
    road, plans, v0 = case
    run = follow(road, plans, 0.0, v0, t0, t_max=900.0)
    assert run.red_crossings == []
    assert run.end_s > max(s for s, _ in plans.values())


NO_HYSTERESIS = MtlaParams(
    v_ref_inset_mps=0.0,
    dead_band_mps=0.0,
    warn_band_mps=0.0,
    entry_factor=1.0,
    entry_width_mps=0.0,
)


def test_hysteresis_keeps_the_warning_steady_under_speed_noise(paper_scenario: Scenario) -> None:
    road, plans = road_from_scenario(paper_scenario), _paper_plans(paper_scenario)
    steady = [follow(road, plans, 0.0, 40 * KMH, 0.0, noise_mps=0.1, seed=k) for k in range(3)]
    raw = [
        follow(road, plans, 0.0, 40 * KMH, 0.0, NO_HYSTERESIS, noise_mps=0.1, seed=k)
        for k in range(3)
    ]
    for run in steady:
        assert run.red_crossings == []
        # on the paper road: speed up, keep, slow down, keep (a few more allowed)
        assert run.changes <= 8, run.changes
    assert sum(r.changes for r in steady) * 3 < sum(r.changes for r in raw)


def test_a_change_needed_against_red_is_not_delayed(kit) -> None:  # type: ignore[no-untyped-def]
    """Previous: green, speed up for the current green. Now the driver is much slower and the
    plan is infeasible: the advice changes at once, although the previous result is recent."""
    corridor = kit.single(200.0, green_s=30.0, red_s=30.0, offset_s=-16.0, limit_kmh=70.0)
    speed_up = advise_mtla(corridor, 0.0, 50 * KMH, 0.0)
    assert speed_up.warning == "green"
    now = advise_mtla(corridor, 5.0, 30 * KMH, 0.1, previous=speed_up)
    assert now.warning == "red" and now.targets == ()
    # A vehicle told nothing (none) that would reach the line on red keeping its speed is
    # warned at once, even for a change smaller than warn_band_mps.
    corridor = kit.single(330.0, green_s=60.0, red_s=30.0, offset_s=-13.0)  # green until 47 s
    quiet = advise_mtla(corridor, 0.0, 7.5, 0.0)
    assert quiet.warning == "none"  # 330 / 7.5 = 44 s, inside [0, 45.5]
    late = advise_mtla(corridor, 0.7, 7.0, 0.1, previous=quiet)
    assert 0.1 + (330.0 - 0.7) / 7.0 > 47.0  # keeping 7 m/s arrives on red
    assert late.v_ref_mps is not None
    assert late.v_ref_mps - 7.0 < MtlaParams().warn_band_mps
    assert late.warning == "green"


def test_dead_band_holds_a_warning_until_well_inside(paper_scenario: Scenario) -> None:
    road = road_from_scenario(paper_scenario)
    corridor = Corridor.from_map(
        road,
        [
            signal_state_from_plan(s.id, road.road_id, s.s_m, s.plan(), 0.0)
            for s in paper_scenario.signals
        ],
    )
    first = advise_mtla(corridor, 0.0, 40 * KMH, 0.0)
    assert first.warning == "green" and first.v_adm_mps is not None

    def inside_by(v: float) -> float:  # how far v is above the lower end of its own v_adm
        r = advise_mtla(corridor, 1.2, v, 0.1, previous=first)
        assert r.v_adm_mps is not None and len(r.targets) == 2
        return v - r.v_adm_mps[0]

    lo_v, hi_v = 12.5, 13.8  # inside_by grows with v (a faster driver needs less)
    assert inside_by(lo_v) < 0.1 < inside_by(hi_v)
    for _ in range(60):
        mid = 0.5 * (lo_v + hi_v)
        lo_v, hi_v = (mid, hi_v) if inside_by(mid) < 0.1 else (lo_v, mid)
    v = hi_v  # 0.1 m/s inside v_adm, less than the dead band (0.3 m/s)
    # 0.1 s later the driver has just entered v_adm: still green, v_ref further inside
    edge = advise_mtla(corridor, 1.2, v, 0.1, previous=first)
    assert edge.warning == "green" and edge.v_ref_mps > v  # type: ignore[operator]
    # after a result without a warning the same state is simply admissible
    quiet = dataclasses.replace(first, warning="none")
    assert advise_mtla(corridor, 1.2, v, 0.1, previous=quiet).warning == "none"
    # well inside: off
    deep = advise_mtla(corridor, 1.2, v + 0.5, 0.1, previous=edge)
    assert deep.warning == "none" and deep.v_ref_mps == v + 0.5


def test_small_changes_are_not_shown_while_the_margin_protects(kit) -> None:  # type: ignore[no-untyped-def]
    # Green until 30 s, 300 m ahead: the shrunk window ends at 28.5 s.
    corridor = kit.single(300.0, green_s=30.0, red_s=30.0, offset_s=0.0)
    v_edge = 600.0 / 28.5 - 10.0  # UAM from 10 m/s arriving at 28.5 s
    assert 300.0 / 10.0 > 28.5  # keeping 10 m/s arrives at 30 s: inside the raw green?
    r = advise_mtla(corridor, 0.0, 10.2, 0.0, MtlaParams(entry_width_mps=0.0))
    # keeping 10.2 m/s arrives at 29.4 s: inside [0, 30), outside [0, 28.5]
    assert r.v_adm_mps is not None and r.v_adm_mps[0] > 10.2
    assert r.warning == "none" and r.v_ref_mps > 10.2  # type: ignore[operator]
    assert r.targets and r.targets[0].arrival_s <= 28.5
    # keeping 9.9 m/s would arrive at 30.3 s, on red: the warning shows at once
    r = advise_mtla(corridor, 0.0, 9.9, 0.0, MtlaParams(entry_width_mps=0.0))
    assert r.warning == "green"
    assert v_edge > 10.0 and not math.isnan(v_edge)
