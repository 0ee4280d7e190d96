"""Ingest keys and what the active map makes of them: `ingest/spat/{signal}` -> the
`map/signal/{signal}` SignalState, `ingest/limit/{road}` -> the `map/road/{road}` Road,
`vehicle/{v}/tyre` -> the `map/friction/{road}` FrictionProfile."""

import time

import zenoh

from services.contract import (
    FrictionProfile,
    Road,
    SignalState,
    SpeedLimitUpdate,
    TyreSample,
    keys,
)
from services.contract.models import SpeedLimitZone

from .checks import fix, get_all, put, schema_valid, spat
from .live import Target, Watch

SiteMap = tuple[Road, dict[str, SignalState]]


def test_spat_put_shows_up_as_signal_state(
    target: Target,
    controller: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, signals = site_map
    signal_id = sorted(signals)[0]
    key = keys.MAP_SIGNAL.key(site=target.site, signal=signal_id)
    watch = Watch(operator, key)
    try:
        t = time.time() + clock_offset
        put(
            controller, keys.SPAT_INGEST.key(site=target.site, signal=signal_id), spat(signal_id, t)
        )
        item = watch.next(lambda r: r.json().get("timestamp") == t, what=f"SignalState at {t}")
    finally:
        watch.close()
    state = SignalState.model_validate(schema_valid("SignalState", item))
    assert (state.signal_id, state.road_id, state.stale) == (signal_id, road.road_id, False)
    assert state.s_m == signals[signal_id].s_m
    assert state.events[0].state == "green"
    assert state.events[0].min_end == t + 20.0
    assert state.source == "contract"
    (got,) = get_all(operator, key)
    assert (SignalState.model_validate(schema_valid("SignalState", got)).timestamp or 0.0) >= t


def test_speed_limit_update_applies_then_clears(
    target: Target, operator: zenoh.Session, site_map: SiteMap, clock_offset: float
) -> None:
    road, _ = site_map
    key = keys.MAP_ROAD.key(site=target.site, road=road.road_id)
    ingest = keys.LIMIT_INGEST.key(site=target.site, road=road.road_id)
    zone = SpeedLimitZone(from_m=100.0, to_m=200.0, limit_mps=5.0)
    watch = Watch(operator, key)

    def limit_at(doc: dict[str, object], s_m: float) -> float:
        r = Road.model_validate(doc)
        return min(seg.limit_mps for seg in r.speed_limit if seg.from_m <= s_m < seg.to_m)

    try:
        t = time.time() + clock_offset
        put(operator, ingest, SpeedLimitUpdate(road_id=road.road_id, timestamp=t, zones=[zone]))
        item = watch.next(lambda r: limit_at(r.json(), 150.0) == 5.0, what="the 5 m/s zone")
        schema_valid("Road", item)
        assert limit_at(item.json(), 50.0) == limit_at(road.model_dump(), 50.0)
        put(operator, ingest, SpeedLimitUpdate(road_id=road.road_id, timestamp=t + 0.1, zones=[]))
        static = limit_at(road.model_dump(), 150.0)
        watch.next(lambda r: limit_at(r.json(), 150.0) == static, what="limits cleared")
    finally:
        watch.close()


def test_tyre_report_moves_the_friction_profile(
    target: Target,
    vehicle: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, _ = site_map
    key = keys.MAP_FRICTION.key(site=target.site, road=road.road_id)
    (before_item,) = get_all(operator, key)
    before = FrictionProfile.model_validate(schema_valid("FrictionProfile", before_item))
    s_m = 0.37 * road.length_m
    mu_before = before.mu_at(s_m)
    watch = Watch(operator, key)
    try:
        t = time.time() + clock_offset
        g = fix(road, target.vehicle, s_m, t)
        report = {"vehicle_id": target.vehicle, "timestamp": t, "lat": g.lat, "lon": g.lon}
        tyre = TyreSample.model_validate({**report, "mu": 0.3, "confidence": 0.9})
        put(vehicle, keys.VEHICLE_TYRE.key(site=target.site, vehicle=target.vehicle), tyre)
        item = watch.next(
            lambda r: FrictionProfile.model_validate(r.json()).mu_at(s_m) < mu_before,
            what=f"friction below {mu_before} at s={s_m:.0f} m",
        )
    finally:
        watch.close()
    after = FrictionProfile.model_validate(schema_valid("FrictionProfile", item))
    assert 0.3 <= after.mu_at(s_m) < mu_before
