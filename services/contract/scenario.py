"""The scenario file format (docs/scenarios.md) and its loader.

A scenario is one JSON file: a road from an origin, fixed-time signals, friction spans,
vehicles, a duration, the network between vehicle and edge, and optionally the vehicle model.
`load_scenario` validates the whole file before anything runs and raises `ScenarioError` whose
message names every offending field (``signals[1].phases: phases sum to 70 s but cycle_s ...``).

Choices where SCENARIOS.md is silent (documented here and tested):
- unknown fields are ignored, so files written for a newer version still load;
- a signal must lie strictly inside the road (0 < s_m < length_m), ids must be unique;
- friction spans must lie inside the road and satisfy from_m < to_m; where no span covers a
  point, `DEFAULT_MU` (0.9, dry asphalt) applies;
- a vehicle must enter inside the road (0 <= start_s_m < length_m);
- a polyline must start at the origin (the origin is the position of abscissa 0), within
  `POLYLINE_ORIGIN_TOLERANCE_M`, and have no repeated consecutive vertices.
"""

import json
import math
from pathlib import Path
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from services.contract.ids import Id
from services.contract.models import MU_MAX, FixedTimePlan, LatLon, PlanPhase

DEFAULT_MU = 0.9
POLYLINE_ORIGIN_TOLERANCE_M = 1.0
"""How far a polyline's first vertex may be from the scenario origin, m."""
_M_PER_DEG = 111_320.0
KMH = 1.0 / 3.6
"""m/s per km/h."""


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the field(s)."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True, allow_inf_nan=False)


class RoadSpec(_Spec):
    """The road: straight from the origin along `heading_deg`, or along `polyline`."""

    id: Id
    length_m: float = Field(gt=0.0, description="road length, m")
    heading_deg: float = Field(0.0, ge=0.0, le=360.0, description="clockwise from north, deg")
    speed_limit_kmh: float = Field(gt=0.0, le=200.0, description="static speed limit, km/h")
    min_speed_kmh: float = Field(0.0, ge=0.0, description="lowest speed to advise, km/h")
    polyline: list[tuple[float, float]] | None = Field(
        None, min_length=2, description="[[lat, lon], ...] replacing the straight line"
    )

    @model_validator(mode="after")
    def _speeds(self) -> Self:
        if self.min_speed_kmh >= self.speed_limit_kmh:
            raise ValueError(
                f"min_speed_kmh {self.min_speed_kmh} must be below speed_limit_kmh "
                f"{self.speed_limit_kmh}"
            )
        for k, (lat, lon) in enumerate(self.polyline or []):
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise ValueError(f"polyline[{k}] = [{lat}, {lon}] is not a valid [lat, lon]")
        return self


class SignalSpec(_Spec):
    """A fixed-time light; its phase list starts at `offset_s + k * cycle_s`."""

    id: Id
    s_m: float = Field(gt=0.0, description="stop-line abscissa, m")
    cycle_s: float = Field(gt=0.0, description="cycle, s")
    offset_s: float = Field(0.0, description="start of a cycle, scenario s")
    phases: list[PlanPhase] = Field(min_length=1)

    @model_validator(mode="after")
    def _phases_fill_cycle(self) -> Self:
        total = sum(p.duration_s for p in self.phases)
        if abs(total - self.cycle_s) > 1e-6 * max(1.0, self.cycle_s):
            raise ValueError(f"phases sum to {total:g} s but cycle_s is {self.cycle_s:g} s")
        return self

    def plan(self) -> FixedTimePlan:
        """This light's plan as the contract's `FixedTimePlan`."""
        return FixedTimePlan(cycle_s=self.cycle_s, offset_s=self.offset_s, phases=self.phases)


class FrictionSpan(_Spec):
    """μ over `[from_m, to_m)`; a later span overrides an earlier one where they overlap."""

    from_m: float = Field(ge=0.0)
    to_m: float = Field(gt=0.0)
    mu: float = Field(ge=0.0, le=MU_MAX)

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.to_m <= self.from_m:
            raise ValueError(f"to_m {self.to_m} must be greater than from_m {self.from_m}")
        return self


class VehicleSpec(_Spec):
    """A vehicle entering the road."""

    id: Id
    start_s_m: float = Field(0.0, ge=0.0, description="entry abscissa, m")
    start_time_s: float = Field(0.0, ge=0.0, description="entry time, scenario s")
    v0_kmh: float = Field(ge=0.0, le=200.0, description="entry speed, km/h")


class NetworkSpec(_Spec):
    """One-way link between vehicle and edge (the paper: 10 ms, 0.1 % loss)."""

    latency_ms: float = Field(10.0, ge=0.0, le=10_000.0)
    loss: float = Field(0.001, ge=0.0, lt=1.0)


class VehicleModel(_Spec):
    """Longitudinal model and energy parameters; defaults are a compact EV.

    Force balance (paper eq. ProbFormulation): m·a + ½·ρ·A_f·C_d·v² + m·g·C_r = F,
    F_min <= F <= F_max, |F| also limited by μ·m·g of the road under the vehicle.
    """

    mass_kg: float = Field(1500.0, gt=0.0, description="vehicle mass, kg")
    frontal_area_m2: float = Field(2.2, gt=0.0, description="frontal area A_f, m^2")
    drag_coefficient: float = Field(0.30, ge=0.0, description="aerodynamic C_d, 1")
    rolling_resistance: float = Field(0.010, ge=0.0, description="rolling C_r, 1")
    air_density_kgpm3: float = Field(1.225, gt=0.0, description="air density ρ, kg/m^3")
    f_max_n: float = Field(4500.0, gt=0.0, description="largest net traction force, N")
    f_min_n: float = Field(-9000.0, lt=0.0, description="largest braking force (negative), N")
    a_max_mps2: float = Field(2.5, gt=0.0, description="largest acceleration, m/s^2")
    a_comfort_mps2: float = Field(2.0, gt=0.0, description="comfortable acceleration, m/s^2")
    d_comfort_mps2: float = Field(2.5, gt=0.0, description="comfortable deceleration, m/s^2")
    jerk_max_mps3: float = Field(2.0, gt=0.0, description="jerk bound for the NMPC, m/s^3")
    traction_efficiency: float = Field(0.90, gt=0.0, le=1.0, description="battery→wheel")
    regen_efficiency: float = Field(0.65, ge=0.0, le=1.0, description="wheel→battery")
    regen_power_max_w: float = Field(40_000.0, ge=0.0, description="regeneration limit, W")
    aux_power_w: float = Field(300.0, ge=0.0, description="auxiliary load, W")
    wheel_radius_m: float = Field(0.31, gt=0.0, description="wheel radius, m")
    gear_ratio: float = Field(9.0, gt=0.0, description="motor to wheel speed ratio")


class Scenario(_Spec):
    """A whole scenario file."""

    name: str = Field(min_length=1)
    description: str = ""
    origin: LatLon
    road: RoadSpec
    signals: list[SignalSpec] = Field(default_factory=list)
    friction: list[FrictionSpan] = Field(default_factory=list)
    vehicles: list[VehicleSpec] = Field(min_length=1)
    duration_s: float = Field(gt=0.0, le=86_400.0)
    network: NetworkSpec = NetworkSpec()
    vehicle_model: VehicleModel = VehicleModel()

    @model_validator(mode="after")
    def _inside_road(self) -> Self:
        length = self.road.length_m
        problems: list[str] = self._polyline_problems()
        for k, sig in enumerate(self.signals):
            if sig.s_m >= length:
                problems.append(f"signals[{k}].s_m: {sig.s_m} m is outside the road (0, {length})")
        ids = [s.id for s in self.signals]
        if len(set(ids)) != len(ids):
            problems.append("signals: duplicate id")
        for k, span in enumerate(self.friction):
            if span.to_m > length + 1e-9:
                problems.append(f"friction[{k}].to_m: {span.to_m} m is past the road end {length}")
        for k, veh in enumerate(self.vehicles):
            if veh.start_s_m >= length:
                problems.append(f"vehicles[{k}].start_s_m: {veh.start_s_m} m is not on the road")
        vids = [v.id for v in self.vehicles]
        if len(set(vids)) != len(vids):
            problems.append("vehicles: duplicate id")
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def _polyline_problems(self) -> list[str]:
        """The polyline starts at the origin and never repeats a vertex (equirectangular
        distances, ample for metre-scale tolerances)."""
        points = self.road.polyline or []
        problems: list[str] = []

        def dist_m(a: tuple[float, float], b: tuple[float, float]) -> float:
            dn = (b[0] - a[0]) * _M_PER_DEG
            de = (b[1] - a[1]) * _M_PER_DEG * math.cos(math.radians(a[0]))
            return math.hypot(de, dn)

        if points:
            gap = dist_m((self.origin.lat, self.origin.lon), points[0])
            if gap > POLYLINE_ORIGIN_TOLERANCE_M:
                problems.append(
                    f"road.polyline[0]: {list(points[0])} is {gap:.1f} m from the origin "
                    f"[{self.origin.lat}, {self.origin.lon}]; the polyline must start there"
                )
        for k in range(1, len(points)):
            if dist_m(points[k - 1], points[k]) < 1e-3:
                problems.append(f"road.polyline[{k}]: repeats the previous vertex")
        return problems

    def mu_at(self, s_m: float) -> float:
        """Scenario friction at abscissa `s_m` (the last matching span wins)."""
        mu = DEFAULT_MU
        for span in self.friction:
            if span.from_m <= s_m < span.to_m:
                mu = span.mu
        return mu

    def signals_by_s(self) -> list[SignalSpec]:
        """Signals ordered by stop-line abscissa."""
        return sorted(self.signals, key=lambda s: s.s_m)


def format_validation_error(exc: ValidationError) -> str:
    """One line per problem, each naming the field path (``signals[1].phases: ...``)."""
    lines = []
    for err in exc.errors():
        path = ""
        for part in err["loc"]:
            path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
        msg = err["msg"].removeprefix("Value error, ")
        lines.append(f"{path or '(file)'}: {msg}")
    return "\n".join(lines)


def parse_scenario(data: Any, source: str = "scenario") -> Scenario:
    """Validate already-parsed JSON data as a `Scenario`."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(
            f"{source} is not a valid scenario:\n{format_validation_error(exc)}"
        ) from exc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raise `ScenarioError` naming what is wrong."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {p}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p} is not UTF-8 text: byte {exc.start}: {exc.reason}") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(
            f"{p} is not JSON: line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from exc
    except RecursionError as exc:
        raise ScenarioError(f"{p} is not a scenario: JSON nested too deeply") from exc
    return parse_scenario(data, str(p))
