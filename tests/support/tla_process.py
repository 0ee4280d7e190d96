"""The `tla` console script as a subprocess, in an environment of its own."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

TLA = Path(sys.executable).parent / "tla"


def clean_env(data_dir: Path) -> dict[str, str]:
    """The environment without inherited `TLA_*` settings, user data under `data_dir`."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("TLA_")}
    env["XDG_DATA_HOME"] = str(data_dir)  # nothing lands in the real user data dir
    env["TLA_LOG_LEVEL"] = "INFO"
    return env


class Process:
    """A `tla` subprocess whose stderr lines are collected as they come."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        assert TLA.exists(), f"console script {TLA} is not installed"
        self.proc = subprocess.Popen(
            [str(TLA), *args], env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)

    def wait_for_line(self, text: str, timeout_s: float = 30.0) -> str:
        """The first stderr line containing `text`; AssertionError (with stderr) if none."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if text in line:
                    return line
            if self.proc.poll() is not None:
                break
            time.sleep(0.02)
        raise AssertionError(f"no line with {text!r}; stderr:\n{''.join(self.lines)}")

    def interrupt(self, sig: int = signal.SIGINT, timeout_s: float = 15.0) -> int:
        """Send `sig` and return the exit code."""
        self.proc.send_signal(sig)
        code = self.proc.wait(timeout_s)
        self._reader.join(5.0)
        return code

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5.0)
