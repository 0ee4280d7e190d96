"""An outside client of a running tla-edge deployment: only `zenoh`, `json`, `pymap3d` and the
standard library, no project code. Positions on the paper road are computed here from the
scenario file's origin and heading (a flat east/north offset, pymap3d's ENU -> geodetic)."""

import json
import math
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pymap3d
import zenoh

TLA = Path(sys.executable).parent / "tla"
SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "paper-corridor-4tl.json"
JSON = "application/json"

Json = dict[str, Any]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(check: Callable[[], bool], timeout_s: float = 10.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            raise AssertionError(f"not in time: {what or check}")
        time.sleep(0.02)


def clean_env(data_dir: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("TLA_")}
    env["XDG_DATA_HOME"] = str(data_dir)  # nothing lands in the real user data dir
    env["TLA_LOG_LEVEL"] = "INFO"
    return env


class Process:
    """A `tla` subprocess whose stderr lines are collected as they come."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        assert TLA.exists(), f"console script {TLA} is not installed"
        self.args = args
        self.proc = subprocess.Popen(
            [str(TLA), *args],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)

    def has_line(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))

    def wait_for_line(self, text: str, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.has_line(text):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"no line with {text!r}; stderr:\n{''.join(self.lines)}")
            time.sleep(0.02)

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait(5.0)
        self._reader.join(5.0)
        return code

    @property
    def running(self) -> bool:
        return self.proc.poll() is None


@dataclass(frozen=True)
class Road:
    """The paper road from the scenario file: straight from the origin along the heading."""

    lat0: float
    lon0: float
    heading_deg: float
    length_m: float
    signals: list[Json]

    @classmethod
    def load(cls, path: Path = SCENARIO) -> "Road":
        doc = json.loads(path.read_text())
        road = doc["road"]
        return cls(
            doc["origin"]["lat"],
            doc["origin"]["lon"],
            road["heading_deg"],
            road["length_m"],
            doc["signals"],
        )

    def latlon(self, s_m: float, left_m: float = 0.0) -> tuple[float, float]:
        """WGS84 position at abscissa `s_m`, `left_m` to the left of the road."""
        h = math.radians(self.heading_deg)
        east = s_m * math.sin(h) - left_m * math.cos(h)
        north = s_m * math.cos(h) + left_m * math.sin(h)
        lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, self.lat0, self.lon0, 0.0)
        return float(lat), float(lon)

    def spat(self, signal: Json, t: float, epoch: float) -> Json:
        """A fixed-time controller's SpatUpdate at time t: the current phase and the plan, whose
        cycles start at `epoch + offset_s + k * cycle_s`."""
        cycle, offset = signal["cycle_s"], epoch + signal["offset_s"]
        start = offset + math.floor((t - offset) / cycle) * cycle
        for phase in signal["phases"]:
            end = start + phase["duration_s"]
            if t < end:
                break
            start = end
        event = {"state": phase["state"], "start": start, "min_end": end, "max_end": end}
        plan = {"cycle_s": cycle, "offset_s": offset, "phases": signal["phases"]}
        return {"signal_id": signal["id"], "timestamp": t, "events": [event], "plan": plan}


@dataclass
class Outside:
    """A Zenoh router session on loopback that every service connects to, as `zenohd` would;
    it is also the test's own client: vehicles publish through it and advisories are collected."""

    endpoint: str
    session: zenoh.Session = field(init=False)
    advisories: "queue.Queue[tuple[float, str, Json]]" = field(default_factory=queue.Queue)
    _held: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("router"))
        conf.insert_json5("listen/endpoints", json.dumps([self.endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)

    def watch_advisories(self, site: str) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            received = time.monotonic()
            self.advisories.put(
                (received, str(sample.key_expr), json.loads(sample.payload.to_bytes()))
            )

        self._held.append(
            self.session.declare_subscriber(f"tla/{site}/vehicle/*/advisory", on_sample)
        )

    def put(self, key: str, doc: Json | bytes | str, encoding: str = JSON) -> None:
        payload = doc if isinstance(doc, bytes | str) else json.dumps(doc)
        self.session.put(key, payload, encoding=encoding)

    def alive(self, site: str) -> list[str]:
        replies = self.session.liveliness().get(f"tla/{site}/alive/**", timeout=2.0)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    def stats(self, site: str, service: str, instance: str) -> Json:
        key = f"tla/{site}/stats/{service}/{instance}"
        for reply in self.session.get(key, timeout=5.0):
            if reply.ok is not None:
                return dict(json.loads(reply.ok.payload.to_bytes()))
        raise AssertionError(f"no stats on {key}")

    def wait_matching(self, key: str, timeout_s: float = 10.0) -> None:
        publisher = self.session.declare_publisher(key)
        try:
            wait_until(
                lambda: publisher.matching_status.matching, timeout_s, f"a subscriber of {key}"
            )
        finally:
            publisher.undeclare()

    def advisories_for(self, vehicle: str, quiet_s: float = 0.4) -> list[tuple[float, Json]]:
        """Advisories received for `vehicle` until none (for anyone) came for `quiet_s`; others'
        are put back."""
        mine: list[tuple[float, Json]] = []
        others: list[tuple[float, str, Json]] = []
        while True:
            try:
                item = self.advisories.get(timeout=quiet_s)
            except queue.Empty:
                break
            if item[2].get("vehicle_id") == vehicle:
                mine.append((item[0], item[2]))
            else:
                others.append(item)
        for item in others:
            self.advisories.put(item)
        return mine

    def close(self) -> None:
        for item in reversed(self._held):
            item.undeclare()
        self.session.close()


class SpatFeed:
    """Every signal of the road, as fixed-time controllers, publishing SPaT every `period_s` with
    wall-clock timestamps for each site given."""

    def __init__(self, outside: Outside, road: Road, sites: list[str], epoch: float) -> None:
        self.outside, self.road, self.sites, self.epoch = outside, road, sites, epoch
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="spat-feed", daemon=True)

    def start(self, period_s: float = 0.5) -> "SpatFeed":
        self.period_s = period_s
        self._thread.start()
        return self

    def publish(self) -> None:
        t = time.time()
        for site in self.sites:
            for sig in self.road.signals:
                self.outside.put(
                    f"tla/{site}/ingest/spat/{sig['id']}", self.road.spat(sig, t, self.epoch)
                )

    def _run(self) -> None:
        while not self._stop.is_set():
            self.publish()
            self._stop.wait(self.period_s)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)


def gps(vehicle: str, lat: float, lon: float, t: float, *, heading: float, speed: float) -> Json:
    return {
        "vehicle_id": vehicle,
        "timestamp": t,
        "lat": lat,
        "lon": lon,
        "heading_deg": heading,
        "speed_mps": speed,
    }


def can(vehicle: str, t: float, speed: float) -> Json:
    return {"vehicle_id": vehicle, "timestamp": t, "speed_mps": speed, "accel_mps2": 0.0}
