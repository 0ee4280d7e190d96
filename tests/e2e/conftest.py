"""Services in their own processes (`tla activemap`, `tla advisory`), linked by the test's own
Zenoh router on loopback (multicast off), and SPaT from fixed-time controllers in the test.

Sites (each with its own active map, all started at once to save time):
- `demo`: SPaT fed every 0.5 s; one advisory process (`Deployment.advisory`, which a test may
  replace by killing it and starting another);
- `quiet`: no SPaT feed (a test feeds it by hand); two advisory shards `0/2` and `1/2`;
- `opt`: SPaT fed; one advisory in `--mode nmpc`.
"""

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from .outside import Outside, Process, Road, SpatFeed, clean_env, free_port, wait_until


@dataclass
class Deployment:
    outside: Outside
    road: Road
    env: dict[str, str]
    epoch: float
    """Wall-clock time the fixed-time plans' cycles are counted from, s."""
    processes: dict[str, Process] = field(default_factory=dict)

    def start(self, name: str, args: list[str]) -> Process:
        proc = Process([*args, "--connect", self.outside.endpoint], self.env)
        self.processes[name] = proc
        return proc

    def start_advisory(self, name: str, site: str, *extra: str) -> Process:
        return self.start(name, ["advisory", "--site", site, "--instance", name, *extra])

    def wait_ready(self, site: str, service: str, instance: str) -> None:
        key = f"tla/{site}/alive/{service}/{instance}"
        wait_until(lambda: key in self.outside.alive(site), 30.0, f"token {key}")
        proc = self.processes[instance]
        assert proc.running, "".join(proc.lines)

    def wait_serving(self, site: str) -> None:
        """Until an advisory's GPS and CAN subscribers are known to the router."""
        for topic in ("gps", "can"):
            self.outside.wait_matching(f"tla/{site}/vehicle/probe/{topic}")

    @property
    def advisory(self) -> Process:
        return self.processes["adv-demo"]


@pytest.fixture(scope="session")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Deployment]:
    data: Path = tmp_path_factory.mktemp("e2e-data")
    outside = Outside(f"tcp/127.0.0.1:{free_port()}")
    road = Road.load()
    dep = Deployment(outside, road, clean_env(data), epoch=time.time() - 1.0)
    for site in ("demo", "quiet", "opt"):
        outside.watch_advisories(site)
    scenario = str(Path(__file__).resolve().parents[2] / "scenarios" / "paper-corridor-4tl.json")
    try:
        for site in ("demo", "quiet", "opt"):
            dep.start(
                f"map-{site}",
                ["activemap", "--map", scenario, "--db", ":memory:", "--site", site,
                 "--instance", f"map-{site}"],
            )  # fmt: skip
        dep.start_advisory("adv-demo", "demo", "--vehicle-timeout", "60")
        dep.start_advisory("shard-0", "quiet", "--shard", "0/2")
        dep.start_advisory("shard-1", "quiet", "--shard", "1/2")
        dep.start_advisory("adv-opt", "opt", "--mode", "nmpc", "--workers", "2")
        for site in ("demo", "quiet", "opt"):
            dep.wait_ready(site, "activemap", f"map-{site}")
        feed = SpatFeed(outside, road, ["demo", "opt"], dep.epoch).start()
        for site, instance in [
            ("demo", "adv-demo"),
            ("quiet", "shard-0"),
            ("quiet", "shard-1"),
            ("opt", "adv-opt"),
        ]:
            dep.wait_ready(site, "advisory", instance)
        for site in ("demo", "quiet", "opt"):
            dep.wait_serving(site)
        yield dep
        feed.stop()
    finally:
        codes = {name: proc.stop() for name, proc in dep.processes.items()}
        outside.close()
    killed = {"adv-demo-killed"}
    assert {n: c for n, c in codes.items() if n not in killed and c != 0} == {}, codes
