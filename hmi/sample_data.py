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


@dataclass(frozen=True)
class Leg:
    """Part of a scripted drive: accelerate at `accel_mps2` towards `v_target_mps` until drive
    time `until_s`; the advisory says `warning` while the speed is still changing."""

    until_s: float
    accel_mps2: float
    v_target_mps: float
    warning: str


PAPER_LEGS: tuple[Leg, ...] = (
    Leg(10.0, 0.3, 13.9, "green"),  # speed up to 50 km/h: TL2 at 650 m is green at ~48 s
    Leg(50.0, 0.0, 13.9, "none"),
    Leg(61.0, -0.4, 9.5, "red"),  # slow down: TL3 at 1000 m turns green at 80 s
    Leg(82.0, 0.0, 9.5, "none"),
    Leg(89.0, -0.3, 7.5, "red"),  # slow down: TL4 at 1350 m turns green at 125 s
    Leg(1e9, 0.0, 7.5, "none"),
)
"""An illustrative drive along the paper corridor entering at 40 km/h at t = 0 — green first
(speed up for the second light), red later (slow for the third and fourth), as the paper's
advised driver does. Made up for pictures and tests; not computed by MTLA."""


@dataclass(frozen=True)
class DriveState:
    """Where a scripted vehicle is at drive time `t_s`: abscissa m, speed m/s, accel m/s^2,
    the warning and reference speed its advisory carries."""

    t_s: float
    s_m: float
    v_mps: float
    a_mps2: float
    warning: str
    v_ref_mps: float


class ScriptedDrive:
    """A vehicle following `legs` from `v0_mps` at `s0_m`, integrated at `dt_s` (Euler)."""

    def __init__(
        self,
        legs: Sequence[Leg] = PAPER_LEGS,
        *,
        v0_mps: float = 40.0 / 3.6,
        s0_m: float = 0.0,
        length_m: float = 1500.0,
        dt_s: float = 0.1,
    ) -> None:
        self.dt_s = dt_s
        self.states: list[DriveState] = []
        t, s, v = 0.0, s0_m, v0_mps
        k = 0
        while s <= length_m and k < len(legs):
            leg = legs[k]
            if t >= leg.until_s:
                k += 1
                continue
            gap = leg.v_target_mps - v
            a = 0.0 if abs(gap) < 1e-9 else leg.accel_mps2
            warning = leg.warning if abs(gap) > 0.05 else "none"
            self.states.append(DriveState(t, s, v, a, warning, leg.v_target_mps))
            v_next = v + a * dt_s
            if (gap > 0 and v_next > leg.v_target_mps) or (gap < 0 and v_next < leg.v_target_mps):
                v_next = leg.v_target_mps
            s += 0.5 * (v + v_next) * dt_s
            v = v_next
            t += dt_s

    @property
    def duration_s(self) -> float:
        """Drive time when the vehicle leaves the road, s."""
        return self.states[-1].t_s if self.states else 0.0

    def at(self, t_s: float) -> DriveState | None:
        """The state at drive time `t_s` (s), or None before the start or after the road."""
        k = round(t_s / self.dt_s)
        return self.states[k] if 0 <= k < len(self.states) else None

    def profile(self, t_s: float, horizon_s: float = 20.0, dt_s: float = 0.5) -> Profile | None:
        """The drive's own next `horizon_s` as an NMPC-like `Profile` (speeds every `dt_s`)."""
        v: list[float] = []
        a: list[float] = []
        for j in range(round(horizon_s / dt_s) + 1):
            st = self.at(t_s + j * dt_s)
            if st is None:
                break
            v.append(st.v_mps)
            a.append(st.a_mps2)
        return Profile(dt_s=dt_s, v_mps=v, a_mps2=a) if len(v) >= 2 else None
