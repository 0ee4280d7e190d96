"""`tla health`: exit 0 iff the service's liveliness token is visible, 1 if not, 2 for a bad
argument — the probe the container health checks run."""

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from ..contract.live import free_port

pytestmark = pytest.mark.zenoh
TLA = Path(sys.executable).parent / "tla"


@pytest.fixture(scope="module")
def endpoint() -> Iterator[str]:
    """A router session holding the token tla/demo/alive/activemap/am-1."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("router"))
    conf.insert_json5("listen/endpoints", json.dumps([ep]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        token = session.liveliness().declare_token("tla/demo/alive/activemap/am-1")
        yield ep
        token.undeclare()


def health(endpoint: str, *args: str, env: dict[str, str] | None = None) -> tuple[int, str]:
    out = subprocess.run(
        [str(TLA), "health", "--connect", endpoint, "--mode", "client", "--timeout", "2", *args],
        capture_output=True,
        text=True,
        env={"PATH": "/usr/bin:/bin", **(env or {})},
        check=False,
        timeout=60,
    )
    return out.returncode, out.stdout + out.stderr


def test_healthy_when_the_token_is_visible(endpoint: str) -> None:
    code, out = health(endpoint, "--service", "activemap")
    assert code == 0, out
    assert "am-1" in out
    assert health(endpoint, "--service", "activemap", "--instance", "am-1")[0] == 0


def test_service_and_instance_come_from_the_environment(endpoint: str) -> None:
    env = {"TLA_HEALTH_SERVICE": "activemap", "TLA_HEALTH_INSTANCE": "am-1"}
    assert health(endpoint, env=env)[0] == 0
    assert health(endpoint, env={**env, "TLA_HEALTH_INSTANCE": "am-2"})[0] == 1


@pytest.mark.parametrize(
    "args",
    [("--service", "advisory"), ("--service", "activemap", "--instance", "am-2")],
    ids=["other-service", "other-instance"],
)
def test_unhealthy_when_no_such_token(endpoint: str, args: tuple[str, ...]) -> None:
    code, out = health(endpoint, *args)
    assert code == 1, out
    assert "unhealthy: no liveliness token on tla/demo/alive/" in out


def test_unhealthy_when_the_router_is_unreachable() -> None:
    code, out = health(f"tcp/127.0.0.1:{free_port()}", "--service", "activemap")
    assert code == 1, out
    assert "unhealthy" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "Missing option '--service'"),
        (("--service", "a/b"), "service id"),
        (("--service", "vehicle"), "vehicles, not services"),
    ],
)
def test_bad_arguments_exit_2(endpoint: str, args: tuple[str, ...], message: str) -> None:
    code, out = health(endpoint, *args)
    assert code == 2 and message in out, out
