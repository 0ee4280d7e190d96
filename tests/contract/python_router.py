"""A stand-in for zenohd when its binary is absent: a Zenoh session in router mode.

    python tests/contract/python_router.py '["tcp/127.0.0.1:7447"]'

No authentication and no access control (the contract tests label a deployment using it and
skip their access-control tests). Runs until SIGINT or SIGTERM.
"""

import json
import signal
import sys
import threading

import zenoh


def main(listen: str) -> None:
    """Serve as a router on the endpoints of the JSON list `listen` until signalled."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("router"))
    conf.insert_json5("listen/endpoints", listen)
    conf.insert_json5("scouting/multicast/enabled", "false")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with zenoh.open(conf):
        stop.wait()


if __name__ == "__main__":
    main(sys.argv[1])
