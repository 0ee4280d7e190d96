"""Free loopback ports and polling until a condition holds."""

import socket
import time
from collections.abc import Callable

import zenoh


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(
    check: Callable[[], bool], timeout_s: float = 5.0, what: str = "", poll_s: float = 0.01
) -> None:
    """Poll `check` every `poll_s` until it is true; AssertionError after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met in time ({timeout_s:g} s): {what or check}")
        time.sleep(poll_s)


def wait_matching(session: zenoh.Session, key: str, timeout_s: float = 5.0) -> None:
    """Until `session` knows a remote subscriber for `key`."""
    publisher = session.declare_publisher(key)
    try:
        wait_until(lambda: publisher.matching_status.matching, timeout_s, f"subscriber of {key}")
    finally:
        publisher.undeclare()
