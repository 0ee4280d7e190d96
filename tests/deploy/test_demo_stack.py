"""The whole demo profile of deploy/compose.yaml under the repository's access control, as
processes on loopback: zenohd, `tla activemap`, `tla advisory`, `tla simulate` and `tla hmi`,
each with its own client configuration. Nothing any of them does may be denied: the simulated
vehicle gets advice, the HMI sees the map, the vehicle and every service's counters."""

import json
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from ..contract.checks import stats_of
from ..contract.live import (
    TLA,
    ZENOH_DIR,
    OwnDeployment,
    Process,
    find_zenohd,
    free_port,
    service_env,
    start_own,
    wait_until,
)

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
ZENOHD, WHY = find_zenohd()


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[OwnDeployment, int]]:
    if ZENOHD is None:
        pytest.skip(f"needs zenohd 1.10.2 to run the stack under its access control: {WHY}")
    work: Path = tmp_path_factory.mktemp("demo-stack")
    own = start_own("demo", ZENOHD, work, "contract-a", "contract-b")
    env, port, ep = service_env(work), free_port(), own.target.endpoint

    def zenoh_args(user: str) -> list[str]:
        config = str(ZENOH_DIR / f"client-{user}.json5")
        return ["--zenoh-config", config, "--connect", ep, "--zenoh-mode", "client"]

    site = ["--site", "demo"]
    own.processes.append(
        Process(
            "hmi",
            [str(TLA), "hmi", "--http", f"127.0.0.1:{port}", *site, *zenoh_args("hmi")],
            work,
            env,
        )
    )
    own.processes.append(
        Process(
            "simulator",
            [
                str(TLA),
                "simulate",
                "--speed",
                "4",
                *site,
                "--instance",
                "sim",
                *zenoh_args("simulator"),
            ],
            work,
            env,
        )
    )
    try:
        yield own, port
    finally:
        codes = own.stop()
    assert {n: c for n, c in codes.items() if c != 0 and n != "zenohd"} == {}, codes


def test_demo_stack_runs_without_a_denial(stack: tuple[OwnDeployment, int]) -> None:
    own, port = stack
    with own.target.open("operator") as operator:

        def advised() -> bool:
            for proc in own.processes:
                assert proc.running, f"{proc.name} exited:\n{proc.log()}"
            try:
                sim = stats_of(operator, "demo", "simulator")
                hmi = stats_of(operator, "demo", "hmi")
            except AssertionError:  # not up yet
                return False
            return bool(
                sim.accepted.get("vehicle-advisory", 0) >= 5
                and hmi.accepted.get("vehicle-advisory", 0) > 0
            )

        wait_until(advised, 60.0, "the simulated vehicle following advice, seen by the HMI")
        amap = stats_of(operator, "demo", "activemap")
        adv = stats_of(operator, "demo", "advisory")
        hmi = stats_of(operator, "demo", "hmi")
    assert amap.accepted["spat-ingest"] > 0 and amap.accepted["vehicle-gps"] > 0
    assert amap.rejected == {}, amap.rejected
    assert set(adv.rejected) <= {"vehicle-gps"}
    assert set(adv.rejected.get("vehicle-gps", {})) <= {"superseded"}
    assert hmi.accepted.get("vehicle-advisory", 0) > 0 and hmi.accepted.get("map-signal", 0) > 0

    def hmi_sees_everything() -> bool:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=5) as r:
            health = json.loads(r.read())
        return bool(health["vehicles"] >= 1 and health["signals"] == 4 and health["roads"] == 1)

    wait_until(hmi_sees_everything, 20.0, "the HMI's view of the site")
