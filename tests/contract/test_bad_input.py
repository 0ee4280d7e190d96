"""Bad input (KEYSPACE.md "Bad input"): refused payloads are counted per key pattern and reason,
publish nothing, leave the last good state, and the services keep serving."""

import json
import time

import zenoh

from services.contract import Road, SignalState, keys
from services.contract.codec import encoding_for
from services.contract.models import GpsSample, SpatUpdate

from .checks import fix, get_all, put, rejected, spat, stats_of
from .live import Target, Watch, wait_until

SiteMap = tuple[Road, dict[str, SignalState]]
JSON = "application/json"


def test_bad_spat_is_counted_and_leaves_the_map_right(
    target: Target,
    controller: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    _, signals = site_map
    first, second = sorted(signals)[:2]
    key = keys.MAP_SIGNAL.key(site=target.site, signal=first)
    t = time.time() + clock_offset - 3.0  # every time used stays in the past: later tests
    put(controller, keys.SPAT_INGEST.key(site=target.site, signal=first), spat(first, t))
    wait_until(lambda: (get_all(operator, key)[0].json()["timestamp"] or 0) >= t, what="good SPaT")
    before_map = get_all(operator, key)[0].json()
    before = stats_of(operator, target.site, "activemap")
    ingest = keys.SPAT_INGEST.key(site=target.site, signal=first)
    watch = Watch(operator, key)
    try:
        controller.put(ingest, b"{not json", encoding=JSON)
        bad = spat(first, t + 1.0).model_dump(mode="json")
        bad["events"] = []  # at least one event is required
        controller.put(ingest, json.dumps(bad), encoding=encoding_for(SpatUpdate))
        backwards = spat(first, t + 1.0).model_dump(mode="json")
        backwards["events"][0]["min_end"] = t - 100.0  # ends before it starts
        controller.put(ingest, json.dumps(backwards), encoding=encoding_for(SpatUpdate))
        put(controller, ingest, spat(second, t + 1.0))  # payload of another signal
        put(controller, ingest, spat(first, t - 5.0))  # older than the current one
        ghost = "contract-no-such-signal"
        put(controller, keys.SPAT_INGEST.key(site=target.site, signal=ghost), spat(ghost, t + 1))
        expected = {
            "bad-json": 1,
            "invalid": 2,
            "id-mismatch": 1,
            "older-than-current": 1,
            "unknown-signal": 1,
        }

        def counted() -> bool:
            now = stats_of(operator, target.site, "activemap")
            return all(
                rejected(now, "spat-ingest", r) - rejected(before, "spat-ingest", r) >= n
                for r, n in expected.items()
            )

        wait_until(counted, what=f"rejections {expected} counted")
        assert watch.drain(0.3) == [], "a refused SPaT changed the published signal state"
    finally:
        watch.close()
    assert get_all(operator, key)[0].json() == before_map, "the last good state did not stay"
    good = spat(first, t + 2.0, state="yellow")
    put(controller, ingest, good)
    wait_until(
        lambda: get_all(operator, key)[0].json()["timestamp"] == t + 2.0, what="still serving"
    )


def test_bad_vehicle_samples_are_counted_and_get_no_advice(
    target: Target,
    vehicle: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, _ = site_map
    v = target.vehicle
    gps_key = keys.VEHICLE_GPS.key(site=target.site, vehicle=v)
    before = stats_of(operator, target.site, "advisory")
    advice = Watch(vehicle, keys.VEHICLE_ADVISORY.key(site=target.site, vehicle=v))
    try:
        t = time.time() + clock_offset
        vehicle.put(gps_key, b"\xff\xfe not json", encoding=JSON)
        wrong_id = fix(road, target.other_vehicle, 60.0, t).model_dump(mode="json")
        vehicle.put(gps_key, json.dumps(wrong_id), encoding=encoding_for(GpsSample))
        off_globe = fix(road, v, 60.0, t).model_dump(mode="json")
        off_globe["lat"] = 123.0
        vehicle.put(gps_key, json.dumps(off_globe), encoding=encoding_for(GpsSample))
        expected = {"bad-json": 1, "id-mismatch": 1, "invalid": 1}

        def counted() -> bool:
            now = stats_of(operator, target.site, "advisory")
            return all(
                rejected(now, "vehicle-gps", r) - rejected(before, "vehicle-gps", r) >= n
                for r, n in expected.items()
            )

        wait_until(counted, what=f"rejections {expected} counted")
        assert [r.json().get("sample_timestamp") for r in advice.drain(0.3)] == []
        put(vehicle, gps_key, fix(road, v, 61.0, t + 0.5))
        item = advice.next(lambda r: r.json().get("sample_timestamp") == t + 0.5, what="advice")
        assert item.json()["vehicle_id"] == v
    finally:
        advice.close()
