"""`tla demo` as a child process on free loopback ports, for browser tests and screenshots.

    with DemoProcess(speed=4.0) as demo:      # returns once the HMI answers /healthz
        page.goto(demo.base_url + "/vehicle/ego")
    demo.returncode, demo.output               # after SIGINT: 0 and everything it logged

The child runs `python -c "from services.cli import main; main()" demo --listen
tcp/127.0.0.1:{free} --http 127.0.0.1:{free} --speed S` with the interpreter running this code
(so the same venv), its output going to a temporary file (a pipe nobody reads would fill up
and block it). `stop()` sends SIGINT, as Ctrl-C would, and waits for the exit.
"""

import json
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from types import TracebackType
from typing import Any

from hmi.testing import free_port

STOP_TIMEOUT_S = 20.0
"""How long `stop()` waits after SIGINT before killing the child, s."""


class DemoError(RuntimeError):
    """The demo did not start, or did not stop by itself."""


class DemoProcess:
    """`tla demo` in a child process; `start()` returns once its HMI answers."""

    def __init__(
        self,
        speed: float = 1.0,
        *,
        extra_args: tuple[str, ...] = (),
        startup_timeout_s: float = 45.0,
    ) -> None:
        self.speed = speed
        self.extra_args = extra_args
        self.startup_timeout_s = startup_timeout_s
        self.zenoh_port = free_port()
        self.http_port = free_port()
        self.base_url = f"http://127.0.0.1:{self.http_port}"
        self.zenoh_endpoint = f"tcp/127.0.0.1:{self.zenoh_port}"
        self.returncode: int | None = None
        self.output = ""
        self.started_at = 0.0
        """`time.monotonic()` when the child was spawned."""
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 (closed in stop())
        self._proc: subprocess.Popen[bytes] | None = None

    def command(self) -> list[str]:
        """The child's command line."""
        return [
            sys.executable,
            "-c",
            "from services.cli import main; main()",
            "demo",
            "--listen",
            self.zenoh_endpoint,
            "--http",
            f"127.0.0.1:{self.http_port}",
            "--speed",
            f"{self.speed:g}",
            *self.extra_args,
        ]

    def get_json(self, path: str, timeout_s: float = 2.0) -> Any:
        """GET `path` of the demo's HMI, decoded JSON (urllib errors propagate)."""
        with urllib.request.urlopen(self.base_url + path, timeout=timeout_s) as response:
            return json.loads(response.read())

    def start(self) -> "DemoProcess":
        """Spawn the demo and wait until `/healthz` answers; DemoError if it exits first or
        does not answer within `startup_timeout_s`."""
        self.started_at = time.monotonic()
        self._proc = subprocess.Popen(
            self.command(), stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        )
        deadline = self.started_at + self.startup_timeout_s
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                self.stop()
                raise DemoError(f"tla demo exited with {self.returncode}:\n{self.output}")
            try:
                if self.get_json("/healthz", timeout_s=1.0).get("status") == "ok":
                    return self
            except (urllib.error.URLError, OSError, ValueError):
                pass
            time.sleep(0.05)
        self.stop()
        raise DemoError(
            f"tla demo did not answer within {self.startup_timeout_s} s:\n{self.output}"
        )

    def stop(self) -> int:
        """SIGINT the child and wait for it (killed after `STOP_TIMEOUT_S`: DemoError);
        keep its exit code and output. Returns the exit code."""
        proc = self._proc
        if proc is None:
            return self.returncode if self.returncode is not None else 0
        self._proc = None
        killed = False
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                killed = True
        self.returncode = proc.returncode
        self._log.seek(0)
        self.output = self._log.read().decode(errors="replace")
        self._log.close()
        if killed:
            raise DemoError(f"tla demo did not stop within {STOP_TIMEOUT_S} s of SIGINT")
        return self.returncode

    def __enter__(self) -> "DemoProcess":
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
