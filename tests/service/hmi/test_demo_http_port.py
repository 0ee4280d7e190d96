"""`tla demo --http` on a port that is taken: a usage error naming the option, no traceback."""

import socket

import pytest
from click.testing import CliRunner

from hmi.testing import free_port
from services.cli import cli

pytestmark = pytest.mark.zenoh


def test_demo_refuses_a_busy_http_port() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = CliRunner().invoke(
            cli,
            ["demo", "--http", f"127.0.0.1:{port}", "--listen", f"tcp/127.0.0.1:{free_port()}"],
        )
    assert result.exit_code == 2, result.output
    assert "'--http'" in result.output and f"127.0.0.1:{port}" in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
