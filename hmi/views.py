"""What the HMI serves (REST and WebSocket JSON): read-only views of its state.

These are the HMI's own API, not key-space payloads; they embed contract models (`Road`,
`MovementEvent`, `Advisory`, ...) unchanged. Times are site time (s) unless named `*_age_s`
(seconds since the HMI received the data, local clock). Speeds m/s, abscissas m.
"""

from typing import Literal

from pydantic import BaseModel, Field

from services.contract import (
    Advisory,
    CanSample,
    FrictionProfile,
    GpsSample,
    MovementEvent,
    Road,
    Target,
)

Localisation = Literal["advisory", "gps", "off-road", "unknown"]
SpeedSource = Literal["can", "gps"]
WarningColour = Literal["green", "red", "none"]


class View(BaseModel):
    """Base of the views."""


class PhaseView(View):
    """One phase of a signal's timeline, [start, end) site time, s; end null: open-ended."""

    state: str
    start: float
    end: float | None


class SignalView(View):
    """A signal as the HMI knows it."""

    signal_id: str
    road_id: str
    s_m: float = Field(description="stop line, m")
    stale: bool = Field(description="published stale, or no phase covers site now")
    published_stale: bool
    expired: bool = Field(description="every known phase has ended")
    state_now: str | None = Field(description="colour at site now")
    next_switch_at: float | None = Field(description="end of the current phase, site time s")
    events: list[MovementEvent]
    timeline: list[PhaseView] = Field(default_factory=list, description="past and future phases")
    age_s: float = Field(description="since the HMI received this signal, s")


class LightAhead(View):
    """A light ahead of a vehicle on its road."""

    signal_id: str
    s_m: float
    distance_m: float
    known: bool = Field(description="a SignalState was received for it")
    stale: bool
    state_now: str | None
    next_switch_at: float | None = Field(description="site time of the next switch, s")
    events: list[MovementEvent]
    target: Target | None = Field(description="the green window the advice aims for")


class VehicleView(View):
    """A vehicle: last samples, last advice, where it is, and what the driver is told."""

    vehicle_id: str
    alive: bool | None = Field(description="liveliness token present; null: never seen")
    age_s: float | None = Field(description="since the latest GPS/CAN/advisory, s")
    stale: bool
    road_id: str | None
    s_m: float | None
    localised_by: Localisation
    speed_mps: float | None
    speed_source: SpeedSource | None
    warning: WarningColour = Field(description="what the driver sees (none when stale)")
    reason: str = Field(description="advisory reason, or no-advisory / stale-advice")
    advised_speed_mps: float | None
    v_adm_mps: tuple[float, float] | None
    mode: str | None
    advisory_age_s: float | None
    advisory: Advisory | None
    gps: GpsSample | None
    can: CanSample | None
    lights_ahead: list[LightAhead]
    trajectory: list[tuple[float, float]] = Field(description="[[t, s], ...], site time s, m")
    advised_path: list[tuple[float, float]] = Field(description="[[t, s], ...] ahead")
    advised_path_kind: Literal["profile", "v-ref", "none"]


class MapView(View):
    """The site's current map."""

    site: str
    site_time: float
    roads: list[Road]
    signals: list[SignalView]
    friction: list[FrictionProfile]


class ServiceView(View):
    """A service instance seen through its liveliness token and its stats."""

    service: str
    instance: str
    alive: bool | None
    stats_age_s: float | None
    accepted_total: int
    rejected_total: int = Field(description="dropped as bad input (every reason but superseded)")
    superseded_total: int = Field(
        description="dropped because a newer message of the same sender replaced it (load "
        "shedding, not an error)"
    )
    rejected: dict[str, dict[str, int]] = Field(
        description="every drop per key pattern and reason, superseded included"
    )


class HealthView(View):
    """Active-map health and message counters."""

    signals_total: int
    signals_fresh: list[str]
    signals_stale: list[str]
    roads: int
    services: list[ServiceView]
    hmi: ServiceView = Field(description="the HMI's own counters")
    rejected_total: int = Field(description="rejected by every service, this HMI included")
    superseded_total: int = Field(description="superseded in every service, this HMI included")
    vehicles_alive: list[str]


class SiteView(View):
    """Everything the operator page shows."""

    kind: Literal["site"] = "site"
    site: str
    site_time: float
    stale_after_s: float
    map: MapView
    vehicles: list[VehicleView]
    health: HealthView


class VehiclePage(View):
    """What a driver page shows: its vehicle (null until seen) and the site's signal health."""

    kind: Literal["vehicle"] = "vehicle"
    site: str
    site_time: float
    stale_after_s: float
    vehicle_id: str
    vehicle: VehicleView | None
    signals_stale: list[str]


class Health(View):
    """`/healthz`."""

    status: Literal["ok"]
    site: str
    instance: str
    zenoh: bool = Field(description="the Zenoh feed is running")
    zenoh_links: int = Field(description="Zenoh peers and routers this HMI is connected to")
    vehicles: int
    signals: int
    roads: int
    websocket_clients: int
