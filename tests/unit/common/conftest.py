"""Two real Zenoh peers on loopback (multicast off), on a free port per test."""

from collections.abc import Iterator

import pytest
import zenoh

from services.common.zenoh_setup import ZenohSettings, build_config
from tests.support.waiting import free_port


@pytest.fixture
def zenoh_pair() -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """(server, client): the server listens on a free loopback port, the client connects."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server = zenoh.open(build_config(ZenohSettings(listen=[endpoint])))
    conf = build_config(ZenohSettings(connect=[endpoint]))
    conf.insert_json5("scouting/delay", "0")  # do not wait 0.5 s for peers to scout
    client = zenoh.open(conf)
    try:
        yield server, client
    finally:
        client.close()
        server.close()
