"""Access control of the router (deploy/zenoh/router.json5): who may connect, put and receive.

Each denial is proven against a positive control on the same path: the forbidden message is
sent first, then (`HEAD_START_S` later, as messages of two sessions are not ordered) an allowed
one; once the allowed one has arrived, and `MARGIN_S` more, the forbidden one must not have —
so a router that let it through fails the test (checked by running them with the router's
access control disabled: every denial test then fails).
"""

import time

import pytest
import zenoh

from services.contract import Advisory, Road, SignalState, keys

from .checks import fix, put, spat
from .live import Target, Watch

SiteMap = tuple[Road, dict[str, SignalState]]
MARGIN_S = 0.5
HEAD_START_S = 0.2


def test_unknown_wrong_or_missing_credentials_are_refused(acl: Target) -> None:
    user = acl.user("vehicle")
    assert user is not None
    for who, password in ((user, "not-the-password"), ("contract-stranger", "x"), (None, None)):
        with pytest.raises(zenoh.ZError):
            zenoh.open(acl.config(who, password)).close()


def test_vehicle_cannot_put_spat(
    *,
    acl: Target,
    vehicle: zenoh.Session,
    controller: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    _, signals = site_map
    signal_id = sorted(signals)[-1]
    ingest = keys.SPAT_INGEST.key(site=acl.site, signal=signal_id)
    watch = Watch(operator, keys.MAP_SIGNAL.key(site=acl.site, signal=signal_id))
    try:
        t = time.time() + clock_offset - 1.0
        put(vehicle, ingest, spat(signal_id, t, state="red", source="forged-by-vehicle"))
        time.sleep(HEAD_START_S)
        put(controller, ingest, spat(signal_id, t + 0.5, source="controller"))
        watch.next(lambda r: r.json()["timestamp"] == t + 0.5, what="the controller's SPaT")
        watch.drain(MARGIN_S)
    finally:
        watch.close()
    assert [r.json()["source"] for r in watch.seen if r.json()["timestamp"] == t] == []


def test_vehicle_cannot_put_another_vehicles_samples(
    acl: Target,
    vehicle: zenoh.Session,
    other_vehicle: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, _ = site_map
    victim = acl.other_vehicle
    gps = keys.VEHICLE_GPS.key(site=acl.site, vehicle=victim)
    advice = Watch(other_vehicle, keys.VEHICLE_ADVISORY.key(site=acl.site, vehicle=victim))
    try:
        t = time.time() + clock_offset
        put(vehicle, gps, fix(road, victim, 80.0, t))  # the payload claims to be the victim
        time.sleep(HEAD_START_S)
        put(other_vehicle, gps, fix(road, victim, 81.0, t + 0.2))
        advice.next(lambda r: r.json()["sample_timestamp"] == t + 0.2, what="victim's advice")
        advice.drain(MARGIN_S)
    finally:
        advice.close()
    assert [r.json()["sample_timestamp"] for r in advice.seen].count(t) == 0


def test_vehicle_cannot_receive_another_vehicles_advisories(
    acl: Target,
    vehicle: zenoh.Session,
    other_vehicle: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, _ = site_map
    victim = acl.other_vehicle
    own = Watch(other_vehicle, keys.VEHICLE_ADVISORY.key(site=acl.site, vehicle=victim))
    spy_one = Watch(vehicle, keys.VEHICLE_ADVISORY.key(site=acl.site, vehicle=victim))
    spy_all = Watch(vehicle, keys.VEHICLE_ADVISORY.wildcard(site=acl.site))
    try:
        t = time.time() + clock_offset
        put(
            other_vehicle,
            keys.VEHICLE_GPS.key(site=acl.site, vehicle=victim),
            fix(road, victim, 90.0, t),
        )
        own.next(lambda r: r.json()["sample_timestamp"] == t, what="the victim's own advice")
        time.sleep(MARGIN_S)
        assert spy_one.drain(0.05) == [] and spy_all.drain(0.05) == []
    finally:
        for w in (own, spy_one, spy_all):
            w.close()


def test_only_the_active_map_writes_the_map(
    *,
    acl: Target,
    vehicle: zenoh.Session,
    controller: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    _, signals = site_map
    signal_id = sorted(signals)[-1]
    key = keys.MAP_SIGNAL.key(site=acl.site, signal=signal_id)
    watch = Watch(operator, key)
    try:
        t = time.time() + clock_offset - 0.5
        forged = signals[signal_id].model_copy(update={"timestamp": t, "source": "forged"})
        for session in (vehicle, controller):
            put(session, key, forged)
        time.sleep(HEAD_START_S)
        put(
            controller,
            keys.SPAT_INGEST.key(site=acl.site, signal=signal_id),
            spat(signal_id, t + 0.1),
        )
        watch.next(lambda r: r.json()["timestamp"] == t + 0.1, what="the active map's state")
        watch.drain(MARGIN_S)
    finally:
        watch.close()
    assert [r.json()["source"] for r in watch.seen if r.json()["source"] == "forged"] == []


def test_only_the_advisory_service_writes_advisories(
    *,
    acl: Target,
    vehicle: zenoh.Session,
    other_vehicle: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, _ = site_map
    v = acl.vehicle
    key = keys.VEHICLE_ADVISORY.key(site=acl.site, vehicle=v)
    watch = Watch(operator, keys.VEHICLE_ADVISORY.wildcard(site=acl.site))
    try:
        t = time.time() + clock_offset
        forged = Advisory(
            vehicle_id=v,
            timestamp=t,
            sample_timestamp=t - 1000.0,
            warning="green",
            reason="ok",
            mode="mtla",
            compute_ms=0.1,
        )
        for session in (vehicle, other_vehicle):
            put(session, key, forged)
        time.sleep(HEAD_START_S)
        put(vehicle, keys.VEHICLE_GPS.key(site=acl.site, vehicle=v), fix(road, v, 95.0, t))
        watch.next(lambda r: r.json()["sample_timestamp"] == t, what="the service's advice")
        watch.drain(MARGIN_S)
    finally:
        watch.close()
    assert [r.key for r in watch.seen if r.json()["sample_timestamp"] == t - 1000.0] == []
