"""Typed Zenoh adapters over two real peers on loopback (services.common.zenoh_io)."""

import asyncio
import json
import threading

import pytest
import zenoh

from services.common.counters import Counters
from services.common.rejects import MessageError
from services.common.runner import BackgroundService
from services.common.zenoh_io import (
    AsyncBridge,
    Declared,
    declare_alive,
    declare_model_subscriber,
    declare_replier,
    declare_stats_queryable,
    encoded,
    put_model,
)
from services.contract import ServiceStats, TyreSample, decode, keys
from tests.support.waiting import wait_matching, wait_until

pytestmark = pytest.mark.zenoh

TYRE_KEYS = keys.VEHICLE_TYRE.wildcard(site="demo")


def tyre(vehicle: str = "ego", mu: float = 0.5, t: float = 1.0) -> TyreSample:
    return TyreSample(vehicle_id=vehicle, timestamp=t, lat=45.5, lon=9.1, mu=mu, confidence=0.8)


def test_subscriber_decodes_checks_and_counts(
    zenoh_pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    server, client = zenoh_pair
    counters = Counters("test", "t1")
    received: list[TyreSample] = []

    def handler(sample: TyreSample) -> None:
        if sample.mu == 1.25:
            raise MessageError("too-slippery", "a rule of the handler")
        if sample.mu == 1.5:
            raise RuntimeError("a bug in the handler")
        received.append(sample)

    sub = declare_model_subscriber(
        server, TYRE_KEYS, keys.VEHICLE_TYRE, TyreSample, handler, counters=counters
    )
    key = keys.VEHICLE_TYRE.key(site="demo", vehicle="ego")
    wait_matching(client, key)

    put_model(client, key, tyre(mu=0.4))
    client.put(key, json.dumps(tyre(mu=0.6).model_dump()))  # plain JSON, no encoding: accepted
    client.put(key, b"{not json", encoding="application/json")
    client.put(key, tyre().model_dump_json(), encoding="text/plain")
    client.put(key, tyre().model_dump_json(), encoding="application/json;tla.GpsSample.v1")
    client.put(key, json.dumps({**tyre().model_dump(), "mu": 7.0}))
    put_model(client, keys.VEHICLE_TYRE.key(site="demo", vehicle="other"), tyre("ego"))
    client.put("tla/demo/vehicle/a b/tyre", tyre("ego").model_dump_json())
    client.delete(key)
    put_model(client, key, tyre(mu=1.25))
    put_model(client, key, tyre(mu=1.5))
    put_model(client, key, tyre(mu=0.7))  # still served after the handler failed

    wait_until(lambda: counters.accepted("vehicle-tyre") == 3)
    wait_until(lambda: counters.rejected("vehicle-tyre") == 9)
    assert [s.mu for s in received] == [0.4, 0.6, 0.7]
    assert counters.snapshot().rejected["vehicle-tyre"] == {
        "bad-json": 1,
        "bad-encoding": 2,
        "invalid": 1,
        "id-mismatch": 1,
        "bad-key": 1,
        "bad-kind": 1,
        "too-slippery": 1,
        "internal-error": 1,
    }
    sub.undeclare()


def test_bridge_runs_handlers_on_the_loop(
    zenoh_pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    server, client = zenoh_pair
    counters = Counters("test", "t1")
    threads: list[int] = []
    loop_thread: list[int] = []
    declared = Declared()

    async def main(stop: asyncio.Event) -> None:
        loop_thread.append(threading.get_ident())
        bridge = AsyncBridge(asyncio.get_running_loop())
        declared.add(
            declare_model_subscriber(
                server,
                TYRE_KEYS,
                keys.VEHICLE_TYRE,
                TyreSample,
                lambda s: threads.append(threading.get_ident()),
                counters=counters,
                bridge=bridge,
            )
        )
        await stop.wait()
        declared.close()

    with BackgroundService(main, "bridge-test"):
        key = keys.VEHICLE_TYRE.key(site="demo", vehicle="ego")
        wait_until(lambda: len(declared) == 1)
        wait_matching(client, key)
        for k in range(20):
            put_model(client, key, tyre(t=float(k)))
        wait_until(lambda: counters.accepted("vehicle-tyre") == 20)
    assert len(threads) == 20
    assert set(threads) == set(loop_thread)
    assert len(declared) == 0


def test_replier_answers_only_the_keys_asked_for(
    zenoh_pair: tuple[zenoh.Session, zenoh.Session],
) -> None:
    server, client = zenoh_pair
    samples = {
        "tla/demo/map/road/r1": tyre("a"),
        "tla/demo/map/signal/s1": tyre("b"),
        "tla/demo/map/signal/s2": tyre("c"),
    }
    queryable = declare_replier(
        server, "tla/demo/map/**", lambda: [encoded(k, m) for k, m in samples.items()]
    )
    failing = declare_replier(server, "tla/demo/broken/**", lambda: 1 / 0)  # type: ignore[arg-type,return-value]

    def get(selector: str) -> dict[str, TyreSample]:
        out = {}
        for reply in client.get(selector, timeout=5.0):
            assert reply.ok is not None, reply.err
            s = reply.ok
            out[str(s.key_expr)] = decode(TyreSample, s.payload.to_bytes(), str(s.encoding))
        return out

    wait_until(lambda: len(get("tla/demo/map/**")) == 3)
    assert get("tla/demo/map/**") == samples
    assert get("tla/demo/map/signal/*") == {k: v for k, v in samples.items() if "/signal/" in k}
    assert get("tla/demo/map/road/r1") == {"tla/demo/map/road/r1": samples["tla/demo/map/road/r1"]}
    assert get("tla/demo/map/road/nothing") == {}
    errors = [r.err for r in client.get("tla/demo/broken/x", timeout=5.0) if r.err is not None]
    assert len(errors) == 1 and "internal error" in errors[0].payload.to_string()
    queryable.undeclare()
    failing.undeclare()


def test_stats_and_liveliness(zenoh_pair: tuple[zenoh.Session, zenoh.Session]) -> None:
    server, client = zenoh_pair
    counters = Counters("activemap", "i7")
    counters.accept("spat-ingest", 4)
    counters.reject("spat-ingest", "invalid")
    declared = Declared()
    declared.add(declare_stats_queryable(server, "demo", counters))
    declared.add(declare_alive(server, "demo", "activemap", "i7"))
    alive_key = keys.ALIVE_SERVICE.key(site="demo", service="activemap", instance="i7")

    def alive() -> list[str]:
        return [
            str(r.ok.key_expr)
            for r in client.liveliness().get(keys.alive_all("demo"), timeout=2.0)
            if r.ok is not None
        ]

    wait_until(lambda: alive() == [alive_key])
    replies = list(client.get(keys.stats_all("demo"), timeout=5.0))
    assert len(replies) == 1 and replies[0].ok is not None
    sample = replies[0].ok
    assert str(sample.key_expr) == "tla/demo/stats/activemap/i7"
    stats = decode(ServiceStats, sample.payload.to_bytes(), str(sample.encoding))
    assert stats.accepted == {"spat-ingest": 4}
    assert stats.rejected == {"spat-ingest": {"invalid": 1}}
    declared.close()
    wait_until(lambda: alive() == [])


def test_background_service_reraises_the_error() -> None:
    async def main(stop: asyncio.Event) -> None:
        await stop.wait()
        raise ValueError("boom")

    service = BackgroundService(main).start()
    assert service.running
    with pytest.raises(ValueError, match="boom"):
        service.stop()
