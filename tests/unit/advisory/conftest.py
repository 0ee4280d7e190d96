"""Builders of roads, plans and corridors for the MTLA tests (exposed as the `kit` fixture)."""

from collections.abc import Sequence

import pytest

from services.advisory.mtla import Corridor
from services.common.signal_timing import signal_state_from_plan
from services.contract import (
    FixedTimePlan,
    FrictionCell,
    FrictionProfile,
    LatLon,
    PlanPhase,
    Road,
    SignalRef,
    SignalState,
    SpeedLimitSegment,
)
from services.contract.scenario import KMH

ROAD_ID = "corridor"


class Kit:
    """Small constructors of contract objects for tests."""

    @staticmethod
    def plan(cycle_s: float, offset_s: float, phases: Sequence[tuple[str, float]]) -> FixedTimePlan:
        return FixedTimePlan(
            cycle_s=cycle_s,
            offset_s=offset_s,
            phases=[PlanPhase(state=c, duration_s=d) for c, d in phases],  # type: ignore[arg-type]
        )

    @staticmethod
    def road(
        length_m: float = 1500.0,
        limit_kmh: float = 50.0,
        min_kmh: float = 20.0,
        segments: Sequence[tuple[float, float, float]] | None = None,
        signals: Sequence[tuple[str, float]] = (),
    ) -> Road:
        """A straight road; `segments` are (from_m, to_m, limit_kmh), else one limit."""
        segs = segments if segments is not None else [(0.0, length_m, limit_kmh)]
        return Road(
            road_id=ROAD_ID,
            length_m=length_m,
            origin=LatLon(lat=45.0, lon=9.0),
            polyline=[(45.0, 9.0), (45.0, 9.02)],
            speed_limit=[
                SpeedLimitSegment(from_m=a, to_m=b, limit_mps=lim * KMH) for a, b, lim in segs
            ],
            min_speed_mps=min_kmh * KMH,
            signals=[SignalRef(signal_id=sid, s_m=s) for sid, s in signals],
        )

    @staticmethod
    def friction(cells: Sequence[tuple[float, float]], cell_m: float = 10.0, default: float = 0.9):  # type: ignore[no-untyped-def]
        return FrictionProfile(
            road_id=ROAD_ID,
            cell_m=cell_m,
            cells=[
                FrictionCell(from_m=a, mu=mu, confidence=1.0, updated_at=0.0) for a, mu in cells
            ],
            default_mu=default,
        )

    @staticmethod
    def states(
        lights: Sequence[tuple[str, float, FixedTimePlan]], t_state: float
    ) -> list[SignalState]:
        return [signal_state_from_plan(sid, ROAD_ID, s, p, t_state) for sid, s, p in lights]

    @classmethod
    def corridor(
        cls,
        lights: Sequence[tuple[str, float, FixedTimePlan]],
        t_state: float = 0.0,
        friction: FrictionProfile | None = None,
        **road_kw: object,
    ) -> Corridor:
        road = cls.road(signals=[(sid, s) for sid, s, _ in lights], **road_kw)  # type: ignore[arg-type]
        return Corridor.from_map(road, cls.states(lights, t_state), friction)

    @classmethod
    def single(
        cls,
        s_m: float,
        green_s: float,
        red_s: float,
        offset_s: float = 0.0,
        t_state: float = 0.0,
        **road_kw: object,
    ) -> Corridor:
        """One light at s_m whose cycle (green then red) starts at offset_s."""
        plan = cls.plan(green_s + red_s, offset_s, [("green", green_s), ("red", red_s)])
        return cls.corridor([("TL1", s_m, plan)], t_state, **road_kw)


@pytest.fixture(scope="session")
def kit() -> type[Kit]:
    """The `Kit` builders."""
    return Kit
