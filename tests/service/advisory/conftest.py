"""The advisory service in this process on a real Zenoh session, and a client session.

The client listens on a free loopback port and each service connects to it (multicast off), so
services can be stopped and started while the client (the vehicles, and the map when a test
serves it) stays.
"""

from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from services.advisory.service import AdvisoryService
from services.common.runner import BackgroundService
from services.contract import keys
from services.contract.scenario import Scenario
from tests.support.waiting import free_port, wait_until

from .harness import (
    SITE,
    TIMEOUT_S,
    Client,
    PaperRoad,
    RunningAdvisory,
    advisory_of,
    session_config,
)


@pytest.fixture(scope="session")
def paper(paper_scenario: Scenario) -> PaperRoad:
    return PaperRoad(paper_scenario)


@pytest.fixture
def client() -> Iterator[Client]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(session_config(listen=endpoint))
    c = Client(session, endpoint)
    sub = session.declare_subscriber(
        keys.VEHICLE_ADVISORY.wildcard(site=SITE), lambda s: c.advisories.put(advisory_of(s))
    )
    try:
        yield c
    finally:
        sub.undeclare()
        session.close()


@pytest.fixture
def start_advisory(client: Client) -> Iterator[Callable[..., RunningAdvisory]]:
    """Start an `AdvisoryService` (keyword arguments as its constructor's) connected to the
    client; returns once its liveliness token is seen and its subscribers match."""
    running: list[RunningAdvisory] = []

    def start(instance: str = "test", **kw: Any) -> RunningAdvisory:
        session = zenoh.open(session_config(connect=client.endpoint))
        service = AdvisoryService(session, site=SITE, instance=instance, **kw)
        runner = BackgroundService(service.run, f"advisory-{instance}").start()
        handle = RunningAdvisory(service, runner, session)
        running.append(handle)
        assert service.ready.wait(TIMEOUT_S)
        wait_until(lambda: client.alive("advisory", instance))
        for pattern in (keys.VEHICLE_GPS, keys.VEHICLE_CAN):
            client.wait_matching(pattern.key(site=SITE, vehicle="probe"))
        if client.serves_map:
            wait_until(lambda: service.site_map.ready)
        return handle

    yield start
    for handle in running:
        if handle.runner.running:
            handle.stop()
