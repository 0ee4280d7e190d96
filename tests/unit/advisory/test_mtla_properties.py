"""Invariants of the non-optimal MTLA over random corridors, plans and states (hypothesis).

The oracles are independent of the implementation: signal colours come straight from the
fixed-time plans, limits from `Road.limit_at`, friction from `FrictionProfile.mu_at`.
"""

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from services.advisory.mtla import G_MPS2, Corridor, MtlaParams, MtlaResult, advise_mtla
from services.common.signal_timing import signal_state_from_plan
from services.contract import (
    Advisory,
    FixedTimePlan,
    FrictionCell,
    FrictionProfile,
    LatLon,
    PlanPhase,
    Reason,
    Road,
    SignalRef,
    SpeedLimitSegment,
)
from services.contract.scenario import DEFAULT_MU, KMH

EPS = 1e-6


@dataclass(frozen=True)
class Case:
    road: Road
    plans: dict[str, FixedTimePlan]
    stale: frozenset[str]
    friction: FrictionProfile | None
    params: MtlaParams
    s: float
    v: float
    t: float
    t_state: float
    prev_dt: float | None  # previous call this long before, slightly different state
    prev_dv: float


@st.composite
def plans(draw: st.DrawFn) -> FixedTimePlan:
    cycle = draw(st.floats(60.0, 120.0))
    green = draw(st.floats(8.0, cycle - 12.0))
    yellow = draw(st.sampled_from([0.0, 3.0, 4.0]))
    red = cycle - green - yellow
    phases = [("green", green), ("yellow", yellow), ("red", red)]
    phases = [p for p in phases if p[1] > 0.0]
    k = draw(st.integers(0, len(phases) - 1))
    phases = phases[k:] + phases[:k]
    return FixedTimePlan(
        cycle_s=cycle,
        offset_s=draw(st.floats(0.0, cycle)),
        phases=[PlanPhase(state=c, duration_s=d) for c, d in phases],  # type: ignore[arg-type]
    )


@st.composite
def cases(draw: st.DrawFn) -> Case:
    n = draw(st.integers(2, 6))
    positions = [draw(st.floats(50.0, 600.0))]
    for _ in range(n - 1):
        positions.append(positions[-1] + draw(st.floats(40.0, 500.0)))
    length = positions[-1] + draw(st.floats(20.0, 300.0))
    cuts = sorted(draw(st.lists(st.floats(10.0, length - 10.0), max_size=2, unique=True)))
    bounds = [0.0, *cuts, length]
    limits = [draw(st.floats(30.0, 70.0)) * KMH for _ in range(len(bounds) - 1)]
    ids = [f"TL{k + 1}" for k in range(n)]
    road = Road(
        road_id="corridor",
        length_m=length,
        origin=LatLon(lat=45.0, lon=9.0),
        polyline=[(45.0, 9.0), (45.0, 9.05)],
        speed_limit=[
            SpeedLimitSegment(from_m=bounds[k], to_m=bounds[k + 1], limit_mps=limits[k])
            for k in range(len(limits))
        ],
        min_speed_mps=draw(st.floats(0.0, 25.0)) * KMH,
        signals=[SignalRef(signal_id=i, s_m=p) for i, p in zip(ids, positions, strict=True)],
    )
    friction = None
    if draw(st.booleans()):
        cell_m = draw(st.floats(10.0, 100.0))
        cells = [
            FrictionCell(
                from_m=k * cell_m, mu=draw(st.floats(0.3, 1.0)), confidence=1.0, updated_at=0
            )
            for k in range(int(length // cell_m) + 1)
            if draw(st.booleans())
        ]
        friction = FrictionProfile(
            road_id="corridor", cell_m=cell_m, cells=cells, default_mu=draw(st.floats(0.3, 1.0))
        )
    params = MtlaParams(
        time_margin_s=draw(st.sampled_from([1.5, 0.0, 3.0])),
        v_ref_choice=draw(st.sampled_from(["feasibility", "efficiency"])),
    )
    t = draw(st.floats(0.0, 200.0))
    return Case(
        road=road,
        plans={i: draw(plans()) for i in ids},
        stale=frozenset(i for i in ids if draw(st.sampled_from([False] * 9 + [True]))),
        friction=friction,
        params=params,
        s=draw(st.floats(-100.0, positions[-1] + 10.0)),
        v=draw(st.one_of(st.floats(0.0, 22.0), st.floats(4.0, 20.0))),
        t=t,
        t_state=t - draw(st.floats(0.0, 3.0)),
        prev_dt=draw(st.sampled_from([None, 0.1, 0.5, 5.0])),
        prev_dv=draw(st.floats(-1.0, 1.0)),
    )


def corridor_of(case: Case) -> Corridor:
    states = []
    for ref in case.road.signals:
        st_ = signal_state_from_plan(
            ref.signal_id, "corridor", ref.s_m, case.plans[ref.signal_id], case.t_state
        )
        if ref.signal_id in case.stale:
            st_ = st_.model_copy(update={"stale": True})
        states.append(st_)
    return Corridor.from_map(case.road, states, case.friction)


def colour(plan: FixedTimePlan, t: float) -> str:
    u = (t - plan.offset_s) % plan.cycle_s
    for ph in plan.phases:
        if u < ph.duration_s:
            return ph.state
        u -= ph.duration_s
    return plan.phases[-1].state


def green_throughout(plan: FixedTimePlan, a: float, b: float) -> bool:
    """Oracle: the plan shows green at every instant of [a, b] (checked on a 0.02 s grid)."""
    n = max(2, math.ceil((b - a) / 0.02) + 1)
    return all(colour(plan, x) == "green" for x in np.linspace(a + EPS, b - EPS, n))


def mu_min(case: Case, a: float, b: float) -> float:
    fr = case.friction
    if fr is None:
        return DEFAULT_MU
    pts = [a] + [x for c in fr.cells for x in (c.from_m, c.from_m + fr.cell_m) if a < x < b]
    return min(fr.mu_at(x) for x in pts)


def limit_min(road: Road, a: float, b: float) -> float:
    pts = [a] + [x for seg in road.speed_limit for x in (seg.from_m, seg.to_m) if a < x < b]
    return min(road.limit_at(x) for x in pts)


def check(case: Case, corridor: Corridor, r: MtlaResult) -> None:
    p = case.params
    s, v, t = case.s, case.v, case.t
    ahead = [ref for ref in sorted(case.road.signals, key=lambda x: x.s_m) if ref.s_m > s]
    Advisory.model_validate(r.to_advisory("ego", t, 0.0).model_dump())  # always valid
    vr, ar = r.reference(10.0, 0.1)
    assert np.all(np.isfinite(vr)) and np.all(np.isfinite(ar)) and np.all(vr >= 0.0)
    assert r.n_green == len(r.targets)
    if not r.active:
        assert r.warning == "none" and r.v_ref_mps is None and not r.targets
        return
    assert ahead
    first = ahead[0]
    l1 = first.s_m - s
    a_fric = p.friction_safety * mu_min(case, s, first.s_m) * G_MPS2
    if first.signal_id in case.stale:
        assert r.reason == Reason.STALE_SPAT and r.warning == "none" and r.v_ref_mps is None
        return
    assert r.v_ref_mps is not None and r.a_ref_mps2 is not None
    v_ref, a_ref = r.v_ref_mps, r.a_ref_mps2
    if not r.targets:
        if r.reason == Reason.NO_FEASIBLE:  # stop advice (issue (c))
            assert r.warning == "red" and v_ref == 0.0 and a_ref <= 0.0
            assert -a_ref <= a_fric + EPS
        else:  # committed: keeps its speed through the end of the green
            assert r.reason == Reason.OK and r.warning == "none" and v_ref == v and a_ref == 0.0
            assert colour(case.plans[first.signal_id], t + l1 / v) == "green"
        return
    # A plan: consecutive lights from the first ahead, none of them stale.
    ids = [x.signal_id for x in r.targets]
    assert ids == [x.signal_id for x in ahead[: len(ids)]]
    assert len(ids) <= p.max_lights and not set(ids) & case.stale
    assert r.v_adm_mps is not None
    lo, hi = r.v_adm_mps
    assert lo - EPS <= v_ref <= hi + EPS
    # v_ref within [v_min, v_limit] (v_min lowered at the first light to what is reachable).
    s_last = r.targets[-1].s_m
    lim = limit_min(case.road, s, s_last)
    assert v_ref <= lim + EPS
    up = min(p.a_comfort_mps2, a_fric)
    dn = min(p.d_comfort_mps2, a_fric)
    reach_entry = math.sqrt(v * v + 2 * up * p.entry_factor * l1)
    v_min = max(p.min_pass_speed_mps, min(case.road.min_speed_mps, lim))
    assert v_ref >= min(v_min, reach_entry) - EPS
    # |a_ref| within comfort and friction (AMC).
    assert a_ref <= up + EPS and -a_ref <= dn + EPS
    # The UAM reaches v_ref exactly at the first stop line.
    if a_ref != 0.0:
        assert (v_ref**2 - v**2) / (2 * a_ref) == np.float64(l1) or math.isclose(
            (v_ref**2 - v**2) / (2 * a_ref), l1, rel_tol=1e-6
        )
    else:
        assert v_ref == v
    # Every planned arrival is inside a green shrunk by the margin (oracle: the plan itself).
    t1 = 2 * l1 / (v + v_ref)
    for target in r.targets:
        arrival = t + t1 + (target.s_m - first.s_m) / v_ref
        assert math.isclose(arrival, target.arrival_s, rel_tol=1e-9, abs_tol=1e-6)
        w0, w1 = target.window
        assert w0 - EPS <= arrival <= w1 + EPS
        m = p.time_margin_s
        assert green_throughout(case.plans[target.signal_id], arrival - m, arrival + m), (
            target,
            arrival,
        )
    # Warning definition.
    if r.warning == "green":
        assert v_ref > v
    elif r.warning == "red":
        assert v_ref < v
    elif not lo <= v <= hi:  # none although v is outside: only a small, red-free change
        assert abs(v_ref - v) <= p.warn_band_mps + EPS
        for target in r.targets:
            keep = t + (target.s_m - s) / v
            assert green_throughout(case.plans[target.signal_id], keep, keep)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_mtla_invariants(case: Case) -> None:
    corridor = corridor_of(case)
    previous = None
    if case.prev_dt is not None:
        previous = advise_mtla(
            corridor,
            case.s - case.v * case.prev_dt,
            max(0.0, case.v + case.prev_dv),
            case.t - case.prev_dt,
            case.params,
        )
    r = advise_mtla(corridor, case.s, case.v, case.t, case.params, previous)
    event(f"{r.reason} {r.warning} passes={len(r.targets)}")
    check(case, corridor, r)
