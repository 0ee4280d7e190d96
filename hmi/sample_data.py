"""Contract messages for a scenario's corridor, as the active map and a vehicle publish them.

Used by the HMI's tests, `hmi.screenshots` and anyone who wants to look at the HMI without the
rest of the system: the road (`services.geometry.road_from_scenario`), the signals' states from
their fixed-time plans (`services.common.signal_timing.signal_state_from_plan`), a friction
profile, and a vehicle's GPS, CAN and advisories at a given abscissa. Times are site time, s
(the scenario's plans are in the same clock, so t = 0 is the scenario start).
"""

from collections.abc import Sequence
from dataclasses import dataclass

from services.common.signal_timing import signal_state_from_plan
from services.contract import (
    Advisory,
    CanSample,
    FrictionCell,
    FrictionProfile,
    GpsSample,
    Profile,
    Road,
    SignalState,
    Target,
)
from services.contract.scenario import DEFAULT_MU, Scenario
from services.geometry import RoadGeometry, road_from_scenario


@dataclass(frozen=True)
class Patch:
    """A stretch of road with a different friction coefficient (e.g. wet), m and 1."""

    from_m: float
    to_m: float
    mu: float


class CorridorSample:
    """Builds the messages of one scenario's road, signals and vehicles."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.road: Road = road_from_scenario(scenario)
        self.geometry = RoadGeometry.from_road(self.road)

    @property
    def road_id(self) -> str:
        """Id of the scenario's road."""
        return self.road.road_id

    def signal_states(self, t: float, *, stale: Sequence[str] = ()) -> list[SignalState]:
        """Every signal's state at site time `t` (s); those in `stale` are marked stale."""
        out = []
        for sig in self.scenario.signals_by_s():
            state = signal_state_from_plan(sig.id, self.road_id, sig.s_m, sig.plan(), t)
            out.append(state.model_copy(update={"stale": True}) if sig.id in stale else state)
        return out

    def friction(
        self, t: float, *, cell_m: float = 50.0, patches: Sequence[Patch] = ()
    ) -> FrictionProfile:
        """Friction per `cell_m` cell: the scenario's μ, overridden by `patches`."""
        cells = []
        s = 0.0
        while s < self.road.length_m:
            mid = s + cell_m / 2
            mu = self.scenario.mu_at(mid)
            for p in patches:
                if p.from_m <= mid < p.to_m:
                    mu = p.mu
            cells.append(FrictionCell(from_m=s, mu=mu, confidence=0.8, updated_at=t))
            s += cell_m
        return FrictionProfile(
            road_id=self.road_id, cell_m=cell_m, cells=cells, default_mu=DEFAULT_MU
        )

    def gps(self, vehicle: str, t: float, s_m: float, v_mps: float) -> GpsSample:
        """The GPS fix of `vehicle` at abscissa `s_m` (m) moving at `v_mps` (m/s)."""
        lat, lon, heading = self.geometry.position_at(s_m)
        return GpsSample(
            vehicle_id=vehicle,
            timestamp=t,
            lat=lat,
            lon=lon,
            heading_deg=heading % 360.0,
            speed_mps=v_mps,
            hdop=0.8,
        )

    def can(self, vehicle: str, t: float, v_mps: float, a_mps2: float = 0.0) -> CanSample:
        """A CAN sample of `vehicle`."""
        return CanSample(vehicle_id=vehicle, timestamp=t, speed_mps=v_mps, accel_mps2=a_mps2)

    def targets(self, t: float, s_m: float, v_mps: float, n: int = 2) -> list[Target]:
        """The next `n` lights ahead with the window of their next green (from the plan)."""
        out: list[Target] = []
        for state in self.signal_states(t):
            if state.s_m < s_m or len(out) >= n:
                continue
            for k, ev in enumerate(state.events):
                if ev.state == "green" and ev.end is not None and ev.end > t:
                    start = ev.start if ev.start is not None else t
                    out.append(
                        Target(
                            signal_id=state.signal_id,
                            s_m=state.s_m,
                            green_index=1 if k <= 1 else 2,
                            window=(max(start, t), ev.end),
                        )
                    )
                    break
        return out

    def advisory(
        self,
        vehicle: str,
        t: float,
        s_m: float | None,
        warning: str,
        *,
        reason: str = "ok",
        v_mps: float = 11.0,
        v_ref_mps: float | None = None,
        a_ref_mps2: float | None = None,
        profile: Profile | None = None,
        mode: str = "mtla",
    ) -> Advisory:
        """An advisory for `vehicle` at `s_m` as the advisory service would publish it."""
        return Advisory.model_validate(
            {
                "vehicle_id": vehicle,
                "timestamp": t,
                "sample_timestamp": t,
                "warning": warning,
                "reason": reason,
                "mode": mode,
                "road_id": self.road_id if s_m is not None else None,
                "s_m": s_m,
                "v_ref_mps": v_ref_mps,
                "a_ref_mps2": a_ref_mps2,
                "v_adm_mps": None
                if v_ref_mps is None
                else (max(0.0, v_ref_mps - 1.0), v_ref_mps + 1.0),
                "targets": [] if s_m is None else self.targets(t, s_m, v_mps),
                "profile": profile,
                "compute_ms": 1.5,
            }
        )
