"""Payload models of the key space, version 1 (KEYSPACE.md). SI units everywhere.

Every model validates what it is given: numbers are finite, speeds are >= 0, latitude and
longitude are in range, 0 <= mu <= 1.5, ids are well formed and events are ordered in time.
Unknown fields are ignored, so a newer producer with more optional fields stays readable.
Times are UNIX seconds (float, UTC) in the clock of the site; under simulation, simulated seconds.

A validation failure raises `pydantic.ValidationError` (a `ValueError`) naming the field.
"""

from enum import StrEnum
from typing import Annotated, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.contract.ids import Id

TIME_EPS_S = 1e-6
"""Tolerance when comparing two times of one message, s."""

MU_MAX = 1.5
"""Largest tyre-road friction coefficient accepted anywhere (dry asphalt with racing tyres)."""

Seconds = Annotated[float, Field(description="UNIX time, s (simulated s under simulation)")]
Metres = Annotated[float, Field(ge=0.0, description="abscissa along the road, m")]
Speed = Annotated[float, Field(ge=0.0, description="speed, m/s")]
Mu = Annotated[float, Field(ge=0.0, le=MU_MAX, description="tyre-road friction coefficient, 1")]
Confidence = Annotated[float, Field(ge=0.0, le=1.0, description="confidence, 0..1")]
Latitude = Annotated[float, Field(ge=-90.0, le=90.0, description="WGS84 latitude, deg")]
Longitude = Annotated[float, Field(ge=-180.0, le=180.0, description="WGS84 longitude, deg")]

SignalColour = Literal["green", "yellow", "red", "dark", "unknown"]
"""Movement state (J2735 eventState): yellow counts as red for the advice (paper, hyp. 3)."""
PlanColour = Literal["green", "yellow", "red"]
Warning = Literal["green", "red", "none"]
Mode = Literal["mtla", "nmpc"]


class Reason(StrEnum):
    """Machine-readable reasons carried by an `Advisory` (more may be added)."""

    OK = "ok"
    INACTIVE = "inactive"
    NO_SIGNAL_DATA = "no-signal-data"
    STALE_SPAT = "stale-spat"
    NO_FEASIBLE = "no-feasible"
    OFF_ROAD = "off-road"
    NO_MAP = "no-map"
    SOLVER_FAILED = "solver-failed"
    DEADLINE = "deadline"


class Contract(BaseModel):
    """Base of every payload: finite numbers, unknown fields ignored, immutable."""

    model_config = ConfigDict(extra="ignore", frozen=True, allow_inf_nan=False)


class LatLon(Contract):
    """A WGS84 position."""

    lat: Latitude
    lon: Longitude


class MovementEvent(Contract):
    """One phase of a signal: the current one first, then predicted ones (J2735 MovementEvent).

    `start` is when the phase began or will begin; `min_end`, `max_end` and `likely_end` bound
    when it ends (None: unknown). For a fixed-time controller all three ends are equal.
    """

    state: SignalColour
    start: Seconds | None = Field(None, description="phase start, UNIX s")
    min_end: Seconds | None = Field(description="earliest phase end, UNIX s; null if unknown")
    max_end: Seconds | None = Field(None, description="latest phase end, UNIX s")
    likely_end: Seconds | None = Field(None, description="most likely phase end, UNIX s")
    confidence: Confidence | None = Field(None, description="confidence in likely_end, 0..1")

    @model_validator(mode="after")
    def _times_in_order(self) -> Self:
        if self.start is not None:
            for name in ("min_end", "max_end", "likely_end"):
                end = getattr(self, name)
                if end is not None and end < self.start - TIME_EPS_S:
                    raise ValueError(f"{name} {end} is before start {self.start}")
        if self.min_end is not None and self.max_end is not None:
            if self.max_end < self.min_end - TIME_EPS_S:
                raise ValueError(f"max_end {self.max_end} is before min_end {self.min_end}")
        if self.likely_end is not None:
            if self.min_end is not None and self.likely_end < self.min_end - TIME_EPS_S:
                raise ValueError(f"likely_end {self.likely_end} is before min_end {self.min_end}")
            if self.max_end is not None and self.likely_end > self.max_end + TIME_EPS_S:
                raise ValueError(f"likely_end {self.likely_end} is after max_end {self.max_end}")
        return self

    @property
    def end(self) -> float | None:
        """Best estimate of the phase end, UNIX s: likely_end, else min_end, else max_end."""
        if self.likely_end is not None:
            return self.likely_end
        return self.min_end if self.min_end is not None else self.max_end


def check_events_ordered(events: list[MovementEvent]) -> None:
    """Raise ValueError unless each event starts no earlier than the previous one ends."""
    for k in range(1, len(events)):
        prev, cur = events[k - 1], events[k]
        if prev.start is not None and cur.start is not None and cur.start < prev.start - TIME_EPS_S:
            raise ValueError(f"events[{k}] starts at {cur.start}, before events[{k - 1}]")
        prev_end = prev.end
        if prev_end is not None and cur.start is not None and cur.start < prev_end - TIME_EPS_S:
            raise ValueError(
                f"events[{k}] starts at {cur.start}, before events[{k - 1}] ends at {prev_end}"
            )
        cur_end = cur.end
        if prev_end is not None and cur_end is not None and cur_end < prev_end - TIME_EPS_S:
            raise ValueError(f"events[{k}] ends at {cur_end}, before events[{k - 1}] ends")


class PlanPhase(Contract):
    """One phase of a fixed-time plan."""

    state: PlanColour
    duration_s: float = Field(gt=0.0, description="phase duration, s")


class FixedTimePlan(Contract):
    """A fixed-time signal plan: the phase list starts at `offset_s + k * cycle_s`."""

    cycle_s: float = Field(gt=0.0, description="cycle length, s")
    offset_s: float = Field(description="time of a cycle start, s (same clock as the SPaT)")
    phases: list[PlanPhase] = Field(min_length=1, description="phases in order, from cycle start")

    @model_validator(mode="after")
    def _phases_fill_cycle(self) -> Self:
        total = sum(p.duration_s for p in self.phases)
        if abs(total - self.cycle_s) > 1e-6 * max(1.0, self.cycle_s):
            raise ValueError(f"phases sum to {total:g} s but cycle_s is {self.cycle_s:g} s")
        return self


class SpatUpdate(Contract):
    """Signal phase and timing as a controller sends it (`tla/{site}/ingest/spat/{signal}`)."""

    signal_id: Id
    timestamp: Seconds
    events: list[MovementEvent] = Field(min_length=1, description="current phase first")
    plan: FixedTimePlan | None = Field(
        None, description="fixed-time plan, if the controller has one"
    )
    source: str | None = Field(None, max_length=200, description="who produced the update")

    @model_validator(mode="after")
    def _events_ordered(self) -> Self:
        check_events_ordered(self.events)
        return self


class SpeedLimitZone(Contract):
    """A dynamic speed limit over part of a road, until an optional expiry time."""

    from_m: Metres
    to_m: Metres
    limit_mps: Speed
    until: Seconds | None = Field(None, description="expiry, UNIX s; null: until cleared")

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.to_m <= self.from_m:
            raise ValueError(f"to_m {self.to_m} must be greater than from_m {self.from_m}")
        return self


class SpeedLimitUpdate(Contract):
    """Dynamic speed limits of one road (`tla/{site}/ingest/limit/{road}`); [] clears them."""

    road_id: Id
    timestamp: Seconds
    zones: list[SpeedLimitZone]


class SignalState(Contract):
    """The active map's validated view of one signal (`tla/{site}/map/signal/{signal}`).

    `events` holds the current phase first; when a fixed-time plan is known, enough future
    phases are filled in that at least three future phase boundaries are listed. A signal with
    no SPaT yet (or none for longer than the active map's timeout) has `stale: true`.
    """

    signal_id: Id
    road_id: Id
    s_m: Metres = Field(description="stop-line abscissa on the road, m")
    timestamp: Seconds | None = Field(description="timestamp of the SPaT this state comes from")
    received_at: Seconds | None = Field(description="when the active map accepted that SPaT")
    stale: bool
    events: list[MovementEvent] = Field(default_factory=list)
    plan: FixedTimePlan | None = None
    source: str | None = None

    @model_validator(mode="after")
    def _events_ordered(self) -> Self:
        check_events_ordered(self.events)
        return self


class SpeedLimitSegment(Contract):
    """The speed limit in force over `[from_m, to_m)` of a road."""

    from_m: Metres
    to_m: Metres
    limit_mps: Speed

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.to_m <= self.from_m:
            raise ValueError(f"to_m {self.to_m} must be greater than from_m {self.from_m}")
        return self


class SignalRef(Contract):
    """Where a signal's stop line is on a road."""

    signal_id: Id
    s_m: Metres = Field(description="stop-line abscissa, m")


class Road(Contract):
    """A road as a path with abscissa s (`tla/{site}/map/road/{road}`)."""

    road_id: Id
    length_m: float = Field(gt=0.0, description="path length, m")
    origin: LatLon = Field(description="position of abscissa 0")
    polyline: list[tuple[Latitude, Longitude]] = Field(
        min_length=2, description="path vertices [lat, lon], deg, from s = 0 to the end"
    )
    speed_limit: list[SpeedLimitSegment] = Field(min_length=1, description="limits along s")
    min_speed_mps: Speed = Field(description="lowest speed the advice may ask for, m/s")
    signals: list[SignalRef] = Field(default_factory=list, description="stop lines, by s")

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        for k, seg in enumerate(self.speed_limit):
            if seg.to_m > self.length_m + 1e-6:
                raise ValueError(f"speed_limit[{k}] ends at {seg.to_m} m, past the road end")
        ids = [s.signal_id for s in self.signals]
        if len(set(ids)) != len(ids):
            raise ValueError("signals: duplicate signal_id")
        for k, sig in enumerate(self.signals):
            if sig.s_m > self.length_m + 1e-6:
                raise ValueError(f"signals[{k}] at {sig.s_m} m is past the road end")
        return self

    def limit_at(self, s_m: float) -> float:
        """Speed limit at abscissa `s_m`, m/s (the last segment's beyond the end)."""
        for seg in self.speed_limit:
            if seg.from_m <= s_m < seg.to_m:
                return seg.limit_mps
        return (
            self.speed_limit[-1].limit_mps
            if s_m >= self.length_m
            else self.speed_limit[0].limit_mps
        )


class FrictionCell(Contract):
    """Estimated friction over `[from_m, from_m + cell_m)`."""

    from_m: Metres
    mu: Mu
    confidence: Confidence
    updated_at: Seconds


class FrictionProfile(Contract):
    """Friction along one road (`tla/{site}/map/friction/{road}`); cells not listed have
    `default_mu`."""

    road_id: Id
    cell_m: float = Field(gt=0.0, description="cell length, m")
    cells: list[FrictionCell] = Field(default_factory=list)
    default_mu: Mu

    def mu_at(self, s_m: float) -> float:
        """Friction coefficient at abscissa `s_m`."""
        for cell in self.cells:
            if cell.from_m <= s_m < cell.from_m + self.cell_m:
                return cell.mu
        return self.default_mu


class CanSample(Contract):
    """A CAN-bus sample (`tla/{site}/vehicle/{vehicle}/can`)."""

    vehicle_id: Id
    timestamp: Seconds
    speed_mps: Speed
    accel_mps2: float | None = Field(None, description="longitudinal acceleration, m/s^2")
    motor_torque_nm: float | None = Field(None, description="motor torque, N m")
    motor_speed_radps: float | None = Field(None, description="motor speed, rad/s")


class GpsSample(Contract):
    """A GNSS fix of the vehicle front (`tla/{site}/vehicle/{vehicle}/gps`)."""

    vehicle_id: Id
    timestamp: Seconds
    lat: Latitude
    lon: Longitude
    heading_deg: float = Field(ge=0.0, lt=360.0, description="course, deg clockwise from north")
    speed_mps: Speed | None = None
    hdop: float | None = Field(None, ge=0.0, description="horizontal dilution of precision")


class TyreSample(Contract):
    """A smart-tyre friction estimate (`tla/{site}/vehicle/{vehicle}/tyre`)."""

    vehicle_id: Id
    timestamp: Seconds
    lat: Latitude
    lon: Longitude
    mu: Mu
    confidence: Confidence


class Target(Contract):
    """A light the advice plans to pass, with the green window it aims for."""

    signal_id: Id
    s_m: Metres
    green_index: int = Field(ge=1, description="1: the next green, 2: the one after")
    window: tuple[Seconds, Seconds] = Field(description="[t0, t1] of the green used, UNIX s")

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.window[1] < self.window[0]:
            raise ValueError("window must be [t0, t1] with t0 <= t1")
        return self


class Profile(Contract):
    """A predicted speed/acceleration profile at a fixed step (NMPC horizon)."""

    dt_s: float = Field(gt=0.0, description="step, s")
    v_mps: list[Speed] = Field(description="speed at each node, m/s (>= 0)")
    a_mps2: list[float] = Field(description="acceleration at each node, m/s^2")

    @model_validator(mode="after")
    def _same_length(self) -> Self:
        if len(self.v_mps) != len(self.a_mps2):
            raise ValueError("v_mps and a_mps2 must have the same length")
        return self


class Advisory(Contract):
    """The advice for one GPS sample (`tla/{site}/vehicle/{vehicle}/advisory`).

    `warning` is green (speed up), red (slow down) or none (no change needed, or no advice:
    then `reason` says why).
    """

    vehicle_id: Id
    timestamp: Seconds = Field(description="when the advice was computed (the sample's clock)")
    sample_timestamp: Seconds = Field(description="timestamp of the GPS sample it answers")
    warning: Warning
    reason: str = Field(pattern=r"^[a-z0-9-]{1,40}$", description="see `Reason`")
    mode: Mode
    road_id: Id | None = None
    s_m: float | None = Field(None, description="vehicle abscissa, m")
    v_ref_mps: Speed | None = None
    a_ref_mps2: float | None = None
    v_adm_mps: tuple[Speed, Speed] | None = Field(None, description="admissible speeds [lo, hi]")
    targets: list[Target] = Field(default_factory=list)
    n_green: int | None = Field(None, ge=0, description="lights ahead the plan passes on green")
    profile: Profile | None = None
    compute_ms: float = Field(ge=0.0, description="time spent computing this advice, ms")

    @model_validator(mode="after")
    def _interval(self) -> Self:
        if self.v_adm_mps is not None and self.v_adm_mps[1] < self.v_adm_mps[0]:
            raise ValueError("v_adm_mps must be [lo, hi] with lo <= hi")
        return self


class ServiceStats(Contract):
    """Counters of one service instance (`tla/{site}/stats/{service}/{instance}`).

    `rejected[key_pattern][reason]` counts dropped messages, e.g.
    ``{"spat-ingest": {"invalid": 3, "older-than-current": 1}}``.
    """

    service: Id
    instance: Id
    timestamp: float = Field(description="wall-clock UNIX time of the snapshot, s")
    accepted: dict[str, int] = Field(default_factory=dict)
    rejected: dict[str, dict[str, int]] = Field(default_factory=dict)


PAYLOAD_MODELS: tuple[type[Contract], ...] = (
    SpatUpdate,
    SpeedLimitUpdate,
    SignalState,
    Road,
    FrictionProfile,
    CanSample,
    GpsSample,
    TyreSample,
    Advisory,
    ServiceStats,
)
"""Every model that travels as a payload; `tla schema` writes one JSON Schema each."""

MODELS_BY_NAME: dict[str, type[Contract]] = {m.__name__: m for m in PAYLOAD_MODELS}
