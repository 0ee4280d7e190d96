"""Accepted/rejected counters with log throttling (services.common.counters)."""

import logging
import threading

import pytest

from services.common.counters import Counters
from services.common.rejects import MessageError
from services.common.throttle import Throttle
from services.contract import ServiceStats


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_counts_and_snapshot() -> None:
    c = Counters("activemap", "a1")
    c.accept("spat-ingest")
    c.accept("spat-ingest", 2)
    c.reject("spat-ingest", "invalid", "x")
    c.reject("spat-ingest", "older-than-current")
    c.reject("vehicle-tyre", "off-road")
    assert c.accepted("spat-ingest") == 3
    assert c.accepted("vehicle-tyre") == 0
    assert c.rejected("spat-ingest") == 2
    assert c.rejected("spat-ingest", "invalid") == 1
    snap = c.snapshot()
    assert isinstance(snap, ServiceStats)
    assert snap.service == "activemap" and snap.instance == "a1"
    assert snap.accepted == {"spat-ingest": 3}
    assert snap.rejected == {
        "spat-ingest": {"invalid": 1, "older-than-current": 1},
        "vehicle-tyre": {"off-road": 1},
    }


def test_counting_is_exact_across_threads() -> None:
    c = Counters("s", "i")

    def work() -> None:
        for _ in range(2000):
            c.accept("p")
            c.reject("p", "invalid")

    threads = [threading.Thread(target=work) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert c.accepted("p") == 16000
    assert c.rejected("p", "invalid") == 16000


def test_each_kind_is_logged_at_most_once_per_interval(caplog: pytest.LogCaptureFixture) -> None:
    clock = FakeClock()
    c = Counters("s", "i", log_interval_s=10.0, monotonic=clock)
    with caplog.at_level(logging.WARNING, logger="tla.s"):
        for k in range(500):
            c.reject("spat-ingest", "bad-json", f"payload {k}")
        c.reject("spat-ingest", "invalid", "other reason")
        c.reject("vehicle-tyre", "bad-json", "other pattern")
        clock.t = 9.9
        c.reject("spat-ingest", "bad-json", "still quiet")
        clock.t = 10.0
        c.reject("spat-ingest", "bad-json", "payload late")
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 4
    assert "spat-ingest (bad-json): payload 0" in lines[0]
    assert "(invalid): other reason" in lines[1]
    assert "vehicle-tyre (bad-json)" in lines[2]
    assert "payload late" in lines[3] and "500 more of this kind" in lines[3]
    assert c.rejected("spat-ingest", "bad-json") == 502


def test_reasons_are_counter_labels() -> None:
    assert MessageError("older-than-current", "m").reason == "older-than-current"
    with pytest.raises(ValueError):
        MessageError("Not A Label", "m")


def test_throttle_defers_the_last_request() -> None:
    clock = FakeClock()
    th = Throttle(0.5, monotonic=clock)
    assert th.request("road")
    assert not th.request("road")
    assert th.request("other")
    assert th.pending == {"road"}
    clock.t = 0.4
    assert th.due() == []
    clock.t = 0.5
    assert th.due() == ["road"]
    assert th.due() == []
    assert not th.request("road")  # it just ran (at 0.5)
    clock.t = 1.0
    assert th.request("road")
    with pytest.raises(ValueError):
        Throttle(-1.0)
