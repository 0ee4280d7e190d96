"""The HMI's REST API, metrics and WebSockets, fed by real Zenoh publications."""

import json
import time

import httpx
import pytest
import zenoh
from prometheus_client.parser import text_string_to_metric_families
from websockets.sync.client import connect

from hmi.sample_data import CorridorSample
from hmi.testing import HmiSite, LiveHmi, key_for, wait_until
from services.common.zenoh_io import encoded
from services.contract import ServiceStats, keys

pytestmark = pytest.mark.zenoh


def _get(site: HmiSite, path: str) -> httpx.Response:
    return httpx.get(site.base_url + path, timeout=5.0)


def _metric(site: HmiSite, name: str, **labels: str) -> float:
    text = _get(site, "/metrics").text
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if sample.name == name and all(sample.labels.get(k) == v for k, v in labels.items()):
                return float(sample.value)
    return 0.0


def _publish_map(site: HmiSite, corridor: CorridorSample, t: float = 10.0) -> None:
    site.publish(corridor.road, corridor.friction(t), *corridor.signal_states(t, stale=["TL4"]))


def _vehicle(site: HmiSite, vid: str) -> dict[str, object] | None:
    r = _get(site, f"/api/vehicles/{vid}")
    return r.json() if r.status_code == 200 else None


def test_openapi_and_offline_docs(hmi_site: HmiSite) -> None:
    spec = _get(hmi_site, "/openapi.json").json()
    for path in ("/api/map", "/api/vehicles", "/api/vehicles/{vehicle_id}", "/healthz", "/metrics"):
        assert path in spec["paths"], path
    assert "VehicleView" in spec["components"]["schemas"]
    docs = _get(hmi_site, "/docs")
    assert docs.status_code == 200 and "/static/js/docs.js" in docs.text
    assert "cdn" not in docs.text.lower()
    assert _get(hmi_site, "/static/js/docs.js").status_code == 200


def test_pages_and_modules_are_served(hmi_site: HmiSite) -> None:
    operator = _get(hmi_site, "/")
    assert operator.status_code == 200 and "<tla-time-space" in operator.text
    driver = _get(hmi_site, "/vehicle/ego")
    assert driver.status_code == 200 and "<tla-warning" in driver.text
    assert _get(hmi_site, "/vehicle/bad%20id").status_code == 404
    js = _get(hmi_site, "/static/js/elements/tla-warning.js")
    assert js.status_code == 200 and "javascript" in js.headers["content-type"]
    assert "customElements.define" in js.text


def test_map_comes_from_zenoh(hmi_site: HmiSite, corridor: CorridorSample) -> None:
    def seen() -> bool:
        _publish_map(hmi_site, corridor)
        m = _get(hmi_site, "/api/map").json()
        return len(m["signals"]) == 4 and bool(m["friction"])

    wait_until(seen, what="the map over Zenoh")
    m = _get(hmi_site, "/api/map").json()
    assert [r["road_id"] for r in m["roads"]] == ["corridor"]
    sig = {s["signal_id"]: s for s in m["signals"]}
    assert sig["TL1"]["state_now"] in ("green", "red") and not sig["TL1"]["stale"]
    assert sig["TL4"]["stale"] and sig["TL4"]["published_stale"]
    assert sig["TL2"]["timeline"], "phase timeline for the diagram"
    health = _get(hmi_site, "/healthz").json()
    assert health["status"] == "ok" and health["zenoh"] and health["signals"] == 4
    assert health["zenoh_links"] == 1  # the test's publishing peer


def test_vehicle_comes_from_zenoh(hmi_site: HmiSite, corridor: CorridorSample) -> None:
    _publish_map(hmi_site, corridor)

    def seen() -> bool:
        t = 12.0
        hmi_site.publish(
            corridor.gps("api1", t, 150.0, 11.0),
            corridor.can("api1", t, 11.2),
            corridor.advisory("api1", t, 150.0, "green", v_ref_mps=13.0),
        )
        v = _vehicle(hmi_site, "api1")
        return v is not None and v["can"] is not None and v["advisory"] is not None

    wait_until(seen, what="vehicle api1")
    v = _vehicle(hmi_site, "api1")
    assert v is not None
    assert (v["warning"], v["reason"], v["localised_by"]) == ("green", "ok", "advisory")
    assert v["s_m"] == 150.0 and v["speed_mps"] == 11.2 and v["advised_speed_mps"] == 13.0
    assert [la["signal_id"] for la in v["lights_ahead"]] == ["TL1", "TL2", "TL3"]
    assert "api1" in [x["vehicle_id"] for x in _get(hmi_site, "/api/vehicles").json()]
    missing = _get(hmi_site, "/api/vehicles/nobody")
    assert missing.status_code == 404 and "nobody" in missing.json()["detail"]


def test_malformed_messages_are_counted_and_dropped(
    hmi_site: HmiSite, corridor: CorridorSample
) -> None:
    good = corridor.advisory("bad1", 5.0, 80.0, "red", v_ref_mps=8.0)
    key = key_for(hmi_site.site, good)
    wait_until(lambda: (hmi_site.publish(good), _vehicle(hmi_site, "bad1"))[1], what="vehicle bad1")
    before = {
        r: _metric(hmi_site, "tla_hmi_messages_rejected_total", key="vehicle-advisory", reason=r)
        for r in ("bad-json", "bad-encoding", "invalid", "id-mismatch")
    }
    s = hmi_site.session
    s.put(key, b"{not json", encoding="application/json")
    s.put(key, good.model_dump_json().encode(), encoding="text/plain")
    s.put(key, b'{"vehicle_id": "bad1", "warning": "purple"}', encoding="application/json")
    other = good.model_copy(update={"vehicle_id": "someone-else"})
    s.put(key, other.model_dump_json().encode(), encoding="application/json")

    def counted() -> bool:
        return all(
            _metric(hmi_site, "tla_hmi_messages_rejected_total", key="vehicle-advisory", reason=r)
            == before[r] + 1
            for r in before
        )

    wait_until(counted, what="four rejections counted")
    v = _vehicle(hmi_site, "bad1")
    assert v is not None and v["warning"] == "red", "the last good advisory stays"
    assert _vehicle(hmi_site, "someone-else") is None
    site = _get(hmi_site, "/api/site").json()
    assert site["health"]["hmi"]["rejected"]["vehicle-advisory"]["bad-json"] >= 1
    assert _get(hmi_site, "/healthz").status_code == 200


def test_other_services_health_via_stats_and_liveliness(hmi_site: HmiSite) -> None:
    s = hmi_site.session
    stats = ServiceStats(
        service="activemap",
        instance="t1",
        timestamp=time.time(),
        accepted={"spat-ingest": 40},
        rejected={"spat-ingest": {"older-than-current": 2, "invalid": 1}},
    )
    key = keys.STATS.key(site=hmi_site.site, service="activemap", instance="t1")
    _, payload, encoding = encoded(key, stats)

    def reply(query: zenoh.Query) -> None:
        with query:
            query.reply(key, payload, encoding=encoding)

    queryable = s.declare_queryable(key, reply)
    token = s.liveliness().declare_token(
        keys.ALIVE_SERVICE.key(site=hmi_site.site, service="activemap", instance="t1")
    )

    def service() -> dict[str, object] | None:
        for svc in _get(hmi_site, "/api/site").json()["health"]["services"]:
            if (svc["service"], svc["instance"]) == ("activemap", "t1"):
                return svc
        return None

    wait_until(
        lambda: (sv := service()) and sv["alive"] and sv["rejected_total"] == 3, what="stats"
    )
    health = _get(hmi_site, "/api/site").json()["health"]
    assert health["rejected_total"] >= 3
    token.undeclare()
    queryable.undeclare()
    wait_until(lambda: (sv := service()) and sv["alive"] is False, what="token gone")


def test_websocket_pushes_changes_and_heartbeats(
    hmi_site: HmiSite, corridor: CorridorSample
) -> None:
    ws_url = hmi_site.base_url.replace("http", "ws") + "/ws/vehicle/ws1"
    with connect(ws_url, open_timeout=5) as ws:
        first = json.loads(ws.recv(timeout=3))
        assert first["kind"] == "vehicle" and first["vehicle_id"] == "ws1"
        assert _metric(hmi_site, "tla_hmi_websocket_clients", page="vehicle") >= 1
        # Nothing changes for ws1: heartbeats still come, about one a second.
        t0 = time.monotonic()
        ws.recv(timeout=3)
        ws.recv(timeout=3)
        assert time.monotonic() - t0 < 2.8
        # An advisory is pushed promptly.
        deadline = time.monotonic() + 5
        warning = None
        while time.monotonic() < deadline and warning != "red":
            hmi_site.publish(corridor.advisory("ws1", 20.0, 200.0, "red", v_ref_mps=9.0))
            snap = json.loads(ws.recv(timeout=3))
            warning = (snap["vehicle"] or {}).get("warning")
        assert warning == "red"
    with connect(hmi_site.base_url.replace("http", "ws") + "/ws/site", open_timeout=5) as ws:
        snap = json.loads(ws.recv(timeout=3))
        assert snap["kind"] == "site" and "health" in snap and "map" in snap


def test_map_is_fetched_from_a_queryable_at_start(corridor: CorridorSample) -> None:
    """An HMI started after the active map gets the whole map with a get on map/**."""
    with LiveHmi(stats_period_s=0.2) as early:
        replies = [
            encoded(key_for(early.site, m), m)
            for m in (corridor.road, *corridor.signal_states(0.0))
        ]

        def answer(query: zenoh.Query) -> None:
            with query:
                for key, payload, encoding in replies:
                    query.reply(key, payload, encoding=encoding)

        queryable = early.session.declare_queryable(keys.map_all(early.site), answer)
        try:
            early.restart()  # a fresh HMI: it must ask
            wait_until(
                lambda: len(_get(early, "/api/map").json()["signals"]) == 4, what="map via get"
            )
        finally:
            queryable.undeclare()
