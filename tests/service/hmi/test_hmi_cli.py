"""`tla hmi` as a process: serves, follows the key space, stops cleanly on SIGINT/SIGTERM."""

import signal
import subprocess
import sys

import httpx
import pytest
import zenoh
from click.testing import CliRunner

from hmi.sample_data import CorridorSample
from hmi.testing import free_port, publish, wait_until
from services.cli import cli
from services.common.zenoh_setup import ZenohSettings, build_config

pytestmark = pytest.mark.zenoh


def test_bad_http_address_is_refused() -> None:
    result = CliRunner().invoke(cli, ["hmi", "--http", "localhost"])
    assert result.exit_code == 2
    assert "HOST:PORT" in result.output


def test_bad_site_is_refused() -> None:
    result = CliRunner().invoke(cli, ["hmi", "--site", "a/b"])
    assert result.exit_code == 2
    assert "site id" in result.output


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_tla_hmi_serves_and_stops_cleanly(corridor: CorridorSample, stop: signal.Signals) -> None:
    zport, hport = free_port(), free_port()
    with zenoh.open(build_config(ZenohSettings(listen=[f"tcp/127.0.0.1:{zport}"]))) as session:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from services.cli import main; main()",
                "hmi",
                "--http",
                f"127.0.0.1:{hport}",
                "--connect",
                f"tcp/127.0.0.1:{zport}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        try:
            base = f"http://127.0.0.1:{hport}"

            def up() -> bool:
                try:
                    return httpx.get(base + "/healthz", timeout=1).status_code == 200
                except httpx.TransportError:
                    return False

            wait_until(up, timeout_s=20, what="tla hmi to answer")

            def has_road() -> bool:
                publish(session, "demo", corridor.road)
                return httpx.get(base + "/healthz", timeout=1).json()["roads"] == 1

            wait_until(has_road, what="the road over Zenoh")
        finally:
            proc.send_signal(stop)
            try:
                out, _ = proc.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                raise
        assert proc.returncode == 0, out.decode(errors="replace")
        assert b"Traceback" not in out
