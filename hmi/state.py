"""The HMI's pure state core: the site's map, its vehicles and the health of the key space.

Fed with decoded contract messages and the local time they were received (`now`, UNIX s of
this machine); answers read-only views (`hmi.views`) for the REST API and the WebSockets.
No Zenoh, no HTTP, no threads: the adapter (`hmi.feed`) calls it from one asyncio loop.

What it keeps:
- map: the latest `Road`, `SignalState` and `FrictionProfile` per id, and per signal the phase
  timeline (`hmi.timeline`) for the time–space diagram;
- vehicles: last GPS, CAN and advisory, where the vehicle is on a road and a bounded (t, s)
  history (`hmi.trajectory`). Localisation (the paper's "Localization" block, done by the
  advisory service): the advisory's `s_m` when an advisory newer than `stale_after_s` has one,
  else the GPS fix map-matched with `services.geometry.MapMatcher`;
- services: liveliness tokens and the `ServiceStats` they answer (rejected-message counters);
- the site clock (`hmi.clock`).

Choices (the issue is silent):
- what the driver sees (`effective_advice`): the latest advisory's warning and reason while it
  is at most `stale_after_s` old; an older one shows `none` with reason `stale-advice` (a stale
  "speed up" must not stay on screen); no advisory yet: `none`, reason `no-advisory`;
- current speed: CAN speed while fresh, else the GPS speed;
- a vehicle's trajectory restarts when it changes road;
- a vehicle silent for `forget_after_s` and without liveliness token is forgotten; beyond
  `max_vehicles` the longest-silent one is dropped;
- lights ahead: stop lines at or ahead of the vehicle on its road, nearest first, at most
  `MAX_LIGHTS_AHEAD`, including the road's stop lines with no `SignalState` yet (unknown);
- a service's drops for a reason in `SHED_REASONS` (load shedding by design, e.g. the
  advisory's `superseded` fixes) are counted in `superseded_total`, not in `rejected_total`:
  they are no sign of bad input, and an operator must not read them as errors.
"""

from dataclasses import dataclass, field

from hmi.clock import SiteClock
from hmi.timeline import Phase, merge_timeline, next_switch
from hmi.trajectory import PathKind, Trajectory, advised_path
from hmi.views import (
    HealthView,
    LightAhead,
    Localisation,
    MapView,
    PhaseView,
    ServiceView,
    SignalView,
    SiteView,
    SpeedSource,
    VehiclePage,
    VehicleView,
    WarningColour,
)
from services.contract import (
    Advisory,
    CanSample,
    FrictionProfile,
    GpsSample,
    Road,
    ServiceStats,
    SignalState,
    keys,
)
from services.contract.ids import InvalidIdError
from services.geometry import MapMatcher, RoadGeometry

MAX_LIGHTS_AHEAD = 3
ADVISED_HORIZON_S = 60.0
"""How far ahead the advised path is drawn, s."""
TRAJECTORY_VIEW_S = 180.0
"""How far back a vehicle view's trajectory goes, s (the operator diagram shows 120 s)."""
TRAJECTORY_MAX_POINTS = 360
"""Most (t, s) points of one vehicle in a view (thinned evenly: one per 0.5 s over 180 s)."""


def _rounded(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """(t, s) to 0.01 s and 0.1 m: plenty for a diagram, a third of the JSON."""
    return [(round(t, 2), round(s, 1)) for t, s in points]


NO_ADVISORY = "no-advisory"
STALE_ADVICE = "stale-advice"


def effective_advice(
    advisory: Advisory | None, advisory_age_s: float | None, stale_after_s: float
) -> tuple[WarningColour, str]:
    """(warning, reason) the driver sees; see the module docstring for the rule."""
    if advisory is None or advisory_age_s is None:
        return "none", NO_ADVISORY
    if advisory_age_s > stale_after_s:
        return "none", STALE_ADVICE
    return advisory.warning, advisory.reason


@dataclass
class _Signal:
    state: SignalState
    received_at: float
    timeline: list[Phase] = field(default_factory=list)


@dataclass
class _Vehicle:
    vehicle_id: str
    trajectory: Trajectory
    gps: GpsSample | None = None
    gps_at: float | None = None
    can: CanSample | None = None
    can_at: float | None = None
    advisory: Advisory | None = None
    advisory_at: float | None = None
    alive: bool | None = None
    road_id: str | None = None
    s_m: float | None = None
    localised_by: Localisation = "unknown"
    last_at: float | None = None

    def touch(self, now: float) -> None:
        self.last_at = now if self.last_at is None else max(self.last_at, now)


@dataclass
class _Service:
    alive: bool | None = None
    stats: ServiceStats | None = None
    stats_at: float | None = None


SHED_REASONS = frozenset({"superseded"})
"""Drop reasons that are load shedding, not rejection: a message replaced by a newer one of
the same sender before it was served (the advisory's one-slot mailbox per vehicle)."""


def _age(now: float, at: float | None) -> float | None:
    return None if at is None else max(0.0, now - at)


def _service_view(
    service: str, instance: str, rec: _Service, now: float, stats: ServiceStats | None = None
) -> ServiceView:
    st = stats if stats is not None else rec.stats
    rejected = {} if st is None else {p: dict(r) for p, r in st.rejected.items()}
    return ServiceView(
        service=service,
        instance=instance,
        alive=rec.alive,
        stats_age_s=_age(now, rec.stats_at) if stats is None else 0.0,
        accepted_total=0 if st is None else sum(st.accepted.values()),
        rejected_total=sum(
            n for r in rejected.values() for why, n in r.items() if why not in SHED_REASONS
        ),
        superseded_total=sum(
            n for r in rejected.values() for why, n in r.items() if why in SHED_REASONS
        ),
        rejected=rejected,
    )


class SiteState:
    """The HMI's view of one site; every `now` is the local receive/read time, UNIX s."""

    def __init__(
        self,
        site: str,
        *,
        instance: str = "hmi",
        stale_after_s: float = 2.0,
        history_s: float = 300.0,
        forget_after_s: float = 600.0,
        max_vehicles: int = 1000,
    ) -> None:
        self.site = site
        self.instance = instance
        self.stale_after_s = stale_after_s
        self.history_s = history_s
        self.forget_after_s = forget_after_s
        self.max_vehicles = max_vehicles
        self.clock = SiteClock()
        self.roads: dict[str, Road] = {}
        self.friction: dict[str, FrictionProfile] = {}
        self._signals: dict[str, _Signal] = {}
        self._vehicles: dict[str, _Vehicle] = {}
        self._services: dict[tuple[str, str], _Service] = {}
        self._matcher: MapMatcher | None = None
        self.bad_geometry: dict[str, str] = {}
        """Roads whose polyline cannot be map-matched: road id -> why."""

    # ---- ingest -------------------------------------------------------------------------

    def on_road(self, road: Road, now: float) -> None:
        """A `Road` from `map/road/{road}`; rebuilds the map matcher."""
        self.roads[road.road_id] = road
        geoms: list[RoadGeometry] = []
        self.bad_geometry.pop(road.road_id, None)
        for r in self.roads.values():
            try:
                geoms.append(RoadGeometry.from_road(r))
            except ValueError as exc:
                self.bad_geometry[r.road_id] = str(exc)
        self._matcher = MapMatcher(geoms)

    def on_signal(self, signal: SignalState, now: float, *, live: bool = True) -> None:
        """A `SignalState` from `map/signal/{signal}` (`live`: from a put, not a get reply)."""
        if live and signal.timestamp is not None:
            self.clock.observe(signal.timestamp, now, strong=False)
        t_now = self.clock.now(now)
        # Before any clock observation site time is unknown: trim nothing rather than all.
        keep_from = t_now - self.history_s if self.clock.observations else float("-inf")
        old = self._signals.get(signal.signal_id)
        timeline = merge_timeline(old.timeline if old else [], signal.events, t_now, keep_from)
        self._signals[signal.signal_id] = _Signal(signal, now, timeline)

    def on_friction(self, profile: FrictionProfile, now: float) -> None:
        """A `FrictionProfile` from `map/friction/{road}`."""
        self.friction[profile.road_id] = profile

    def on_gps(self, gps: GpsSample, now: float, *, live: bool = True) -> None:
        """A `GpsSample`; localises by map matching unless a fresh advisory already does."""
        if live:
            self.clock.observe(gps.timestamp, now)
        rec = self._vehicle(gps.vehicle_id, now)
        rec.gps, rec.gps_at = gps, now
        rec.touch(now)
        adv = rec.advisory
        adv_age = _age(now, rec.advisory_at)
        if (
            adv is not None
            and adv.s_m is not None
            and adv_age is not None
            and adv_age <= self.stale_after_s
        ):
            return
        match = (
            self._matcher.match(gps.lat, gps.lon, gps.heading_deg, gps.speed_mps)
            if self._matcher is not None
            else None
        )
        if match is None:
            rec.road_id, rec.s_m = None, None
            rec.localised_by = "unknown" if self._matcher is None else "off-road"
            return
        self._place(rec, match.road_id, match.s_m, gps.timestamp, "gps")

    def on_can(self, can: CanSample, now: float, *, live: bool = True) -> None:
        """A `CanSample`."""
        if live:
            self.clock.observe(can.timestamp, now)
        rec = self._vehicle(can.vehicle_id, now)
        rec.can, rec.can_at = can, now
        rec.touch(now)

    def on_advisory(self, advisory: Advisory, now: float, *, live: bool = True) -> None:
        """An `Advisory`; its `s_m` localises the vehicle."""
        if live:
            self.clock.observe(advisory.timestamp, now)
        rec = self._vehicle(advisory.vehicle_id, now)
        rec.advisory, rec.advisory_at = advisory, now
        rec.touch(now)
        if advisory.s_m is not None and advisory.road_id is not None:
            self._place(rec, advisory.road_id, advisory.s_m, advisory.sample_timestamp, "advisory")
        elif advisory.reason == "off-road":
            rec.road_id, rec.s_m, rec.localised_by = None, None, "off-road"

    def on_alive(self, key: str, present: bool, now: float) -> bool:
        """A liveliness token appeared (`present`) or went; False if `key` is not one of ours."""
        pattern = keys.pattern_of(key)
        try:
            if pattern is keys.ALIVE_VEHICLE:
                ids = pattern.parse(key)
                if ids["site"] != self.site:
                    return False
                self._vehicle(ids["vehicle"], now).alive = present
                return True
            if pattern is keys.ALIVE_SERVICE:
                ids = pattern.parse(key)
                if ids["site"] != self.site:
                    return False
                self._services.setdefault(
                    (ids["service"], ids["instance"]), _Service()
                ).alive = present
                return True
        except InvalidIdError:
            return False
        return False

    def on_stats(self, stats: ServiceStats, now: float) -> None:
        """A `ServiceStats` answered on `stats/{service}/{instance}` (this HMI's own ignored)."""
        if (stats.service, stats.instance) == ("hmi", self.instance):
            return
        rec = self._services.setdefault((stats.service, stats.instance), _Service())
        rec.stats, rec.stats_at = stats, now

    def prune(self, now: float) -> None:
        """Forget vehicles silent for `forget_after_s` that hold no liveliness token."""
        for vid in [
            v
            for v, rec in self._vehicles.items()
            if rec.alive is not True
            and (rec.last_at is None or now - rec.last_at > self.forget_after_s)
        ]:
            del self._vehicles[vid]

    def _vehicle(self, vehicle_id: str, now: float) -> _Vehicle:
        rec = self._vehicles.get(vehicle_id)
        if rec is None:
            if len(self._vehicles) >= self.max_vehicles:
                oldest = min(self._vehicles.values(), key=lambda r: r.last_at or float("-inf"))
                del self._vehicles[oldest.vehicle_id]
            rec = _Vehicle(vehicle_id, self._new_trajectory())
            self._vehicles[vehicle_id] = rec
        return rec

    def _new_trajectory(self) -> Trajectory:
        return Trajectory(max_points=max(10, int(self.history_s / 0.2) + 1), min_dt_s=0.2)

    def _place(self, rec: _Vehicle, road_id: str, s_m: float, t: float, by: Localisation) -> None:
        if rec.road_id is not None and rec.road_id != road_id:
            rec.trajectory = self._new_trajectory()
        rec.road_id, rec.s_m, rec.localised_by = road_id, s_m, by
        rec.trajectory.add(t, s_m)
        rec.trajectory.trim(t - self.history_s)

    # ---- views --------------------------------------------------------------------------

    @property
    def vehicle_ids(self) -> list[str]:
        """Ids of the vehicles tracked, sorted."""
        return sorted(self._vehicles)

    @property
    def signal_count(self) -> int:
        """Signals with a `SignalState`."""
        return len(self._signals)

    def site_time(self, now: float) -> float:
        """Site time at local time `now`, s."""
        return self.clock.now(now)

    def _signal_view(self, sig: _Signal, now: float, with_timeline: bool) -> SignalView:
        t = self.site_time(now)
        state_now, switch_at = next_switch(sig.state.events, t)
        expired = state_now is None
        return SignalView(
            signal_id=sig.state.signal_id,
            road_id=sig.state.road_id,
            s_m=sig.state.s_m,
            stale=sig.state.stale or expired,
            published_stale=sig.state.stale,
            expired=expired,
            state_now=state_now,
            next_switch_at=switch_at,
            events=list(sig.state.events),
            timeline=[PhaseView(state=p.state, start=p.start, end=p.end) for p in sig.timeline]
            if with_timeline
            else [],
            age_s=max(0.0, now - sig.received_at),
        )

    def signal_views(self, now: float, *, with_timeline: bool = True) -> list[SignalView]:
        """Every signal with a `SignalState`, by road then stop line."""
        views = [self._signal_view(s, now, with_timeline) for s in self._signals.values()]
        return sorted(views, key=lambda v: (v.road_id, v.s_m, v.signal_id))

    def map_view(self, now: float) -> MapView:
        """The whole current map."""
        return MapView(
            site=self.site,
            site_time=self.site_time(now),
            roads=[self.roads[r] for r in sorted(self.roads)],
            signals=self.signal_views(now),
            friction=[self.friction[r] for r in sorted(self.friction)],
        )

    def _lights_ahead(self, rec: _Vehicle, now: float) -> list[LightAhead]:
        if rec.road_id is None or rec.s_m is None:
            return []
        s = rec.s_m
        targets = {t.signal_id: t for t in (rec.advisory.targets if rec.advisory else [])}
        found: dict[str, LightAhead] = {}
        for sig in self._signals.values():
            if sig.state.road_id == rec.road_id and sig.state.s_m >= s:
                v = self._signal_view(sig, now, with_timeline=False)
                found[v.signal_id] = LightAhead(
                    signal_id=v.signal_id,
                    s_m=v.s_m,
                    distance_m=v.s_m - s,
                    known=True,
                    stale=v.stale,
                    state_now=v.state_now,
                    next_switch_at=v.next_switch_at,
                    events=v.events,
                    target=targets.get(v.signal_id),
                )
        road = self.roads.get(rec.road_id)
        for ref in road.signals if road else []:
            if ref.signal_id not in found and ref.s_m >= s:
                found[ref.signal_id] = LightAhead(
                    signal_id=ref.signal_id,
                    s_m=ref.s_m,
                    distance_m=ref.s_m - s,
                    known=False,
                    stale=True,
                    state_now=None,
                    next_switch_at=None,
                    events=[],
                    target=targets.get(ref.signal_id),
                )
        return sorted(found.values(), key=lambda la: la.distance_m)[:MAX_LIGHTS_AHEAD]

    def _speed(self, rec: _Vehicle, now: float) -> tuple[float | None, SpeedSource | None]:
        can_age = _age(now, rec.can_at)
        if rec.can is not None and can_age is not None and can_age <= self.stale_after_s:
            return rec.can.speed_mps, "can"
        if rec.gps is not None and rec.gps.speed_mps is not None:
            return rec.gps.speed_mps, "gps"
        if rec.can is not None:
            return rec.can.speed_mps, "can"
        return None, None

    def _vehicle_view(self, rec: _Vehicle, now: float, with_history: bool) -> VehicleView:
        adv_age = _age(now, rec.advisory_at)
        warning, reason = effective_advice(rec.advisory, adv_age, self.stale_after_s)
        fresh_adv = rec.advisory if reason not in (NO_ADVISORY, STALE_ADVICE) else None
        speed, source = self._speed(rec, now)
        age = _age(now, rec.last_at)
        t = self.site_time(now)
        kind: PathKind = "none"
        path: list[tuple[float, float]] = []
        if with_history and fresh_adv is not None:
            road = self.roads.get(fresh_adv.road_id or "")
            kind, path = advised_path(fresh_adv, ADVISED_HORIZON_S, road.length_m if road else None)
        return VehicleView(
            vehicle_id=rec.vehicle_id,
            alive=rec.alive,
            age_s=age,
            stale=age is None or age > self.stale_after_s,
            road_id=rec.road_id,
            s_m=rec.s_m,
            localised_by=rec.localised_by,
            speed_mps=speed,
            speed_source=source,
            warning=warning,
            reason=reason,
            advised_speed_mps=fresh_adv.v_ref_mps if fresh_adv else None,
            v_adm_mps=fresh_adv.v_adm_mps if fresh_adv else None,
            mode=rec.advisory.mode if rec.advisory else None,
            advisory_age_s=adv_age,
            advisory=rec.advisory,
            gps=rec.gps,
            can=rec.can,
            lights_ahead=self._lights_ahead(rec, now),
            trajectory=_rounded(
                rec.trajectory.points(
                    t - min(self.history_s, TRAJECTORY_VIEW_S), TRAJECTORY_MAX_POINTS
                )
            )
            if with_history
            else [],
            advised_path=_rounded(path),
            advised_path_kind=kind,
        )

    def vehicle_view(
        self, vehicle_id: str, now: float, *, with_history: bool = True
    ) -> VehicleView | None:
        """One vehicle, or None if unknown."""
        rec = self._vehicles.get(vehicle_id)
        return None if rec is None else self._vehicle_view(rec, now, with_history)

    def vehicle_views(self, now: float, *, with_history: bool = True) -> list[VehicleView]:
        """Every vehicle, by id."""
        return [self._vehicle_view(self._vehicles[v], now, with_history) for v in self.vehicle_ids]

    def _stale_signal_ids(self, signals: list[SignalView]) -> tuple[list[str], list[str]]:
        fresh = [s.signal_id for s in signals if not s.stale]
        stale = {s.signal_id for s in signals if s.stale}
        known = {s.signal_id for s in signals}
        for road in self.roads.values():
            stale.update(r.signal_id for r in road.signals if r.signal_id not in known)
        return sorted(fresh), sorted(stale)

    def health_view(self, now: float, own: ServiceStats | None = None) -> HealthView:
        """Signals fresh or stale, services and their rejected counters (`own`: this HMI's)."""
        signals = self.signal_views(now, with_timeline=False)
        fresh, stale = self._stale_signal_ids(signals)
        services = [
            _service_view(svc, inst, rec, now)
            for (svc, inst), rec in sorted(self._services.items())
            if (svc, inst) != ("hmi", self.instance)
        ]
        me = self._services.get(("hmi", self.instance), _Service(alive=True))
        hmi = _service_view("hmi", self.instance, me, now, stats=own)
        return HealthView(
            signals_total=len(fresh) + len(stale),
            signals_fresh=fresh,
            signals_stale=stale,
            roads=len(self.roads),
            services=services,
            hmi=hmi,
            rejected_total=hmi.rejected_total + sum(s.rejected_total for s in services),
            superseded_total=hmi.superseded_total + sum(s.superseded_total for s in services),
            vehicles_alive=sorted(v for v, rec in self._vehicles.items() if rec.alive),
        )

    def site_view(self, now: float, own: ServiceStats | None = None) -> SiteView:
        """The operator page's snapshot."""
        self.prune(now)
        return SiteView(
            site=self.site,
            site_time=self.site_time(now),
            stale_after_s=self.stale_after_s,
            map=self.map_view(now),
            vehicles=self.vehicle_views(now),
            health=self.health_view(now, own),
        )

    def vehicle_page(self, vehicle_id: str, now: float) -> VehiclePage:
        """A driver page's snapshot."""
        signals = self.signal_views(now, with_timeline=False)
        return VehiclePage(
            site=self.site,
            site_time=self.site_time(now),
            stale_after_s=self.stale_after_s,
            vehicle_id=vehicle_id,
            vehicle=self.vehicle_view(vehicle_id, now, with_history=False),
            signals_stale=self._stale_signal_ids(signals)[1],
        )
