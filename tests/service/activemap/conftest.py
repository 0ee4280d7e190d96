"""The active map served in this process on a real Zenoh session, and a client session.

The client listens on a free loopback port and the service connects to it (multicast off), so
a service can be stopped and started again on the same database while the client stays.
"""

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from services.activemap.core import ActiveMap, MapConfig
from services.activemap.service import ActiveMapService
from services.activemap.store import MapStore
from services.common.runner import BackgroundService
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import keys
from services.contract.scenario import Scenario
from tests.support.waiting import free_port, wait_until

from .harness import INSTANCE, SITE, TIMEOUT_S, Client, RunningMap


@pytest.fixture
def client() -> Iterator[Client]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(build_config(ZenohSettings(listen=[endpoint])))
    c = Client(session, endpoint)
    sub = session.declare_subscriber(keys.map_all(SITE), c.published.put)
    try:
        yield c
    finally:
        sub.undeclare()
        session.close()


@pytest.fixture
def start_map(
    client: Client, paper_scenario: Scenario, tmp_path: Path
) -> Iterator[Callable[..., RunningMap]]:
    """Start the active map of the paper road (database in tmp_path unless given)."""
    running: list[RunningMap] = []

    def start(
        db: Path | None = None, spat_timeout_s: float = 2.0, friction_interval_s: float = 0.05
    ) -> RunningMap:
        conf = build_config(ZenohSettings(connect=[client.endpoint]))
        conf.insert_json5("scouting/delay", "0")  # do not wait 0.5 s for peers to scout
        session = zenoh.open(conf)
        store = MapStore(db or tmp_path / "activemap.db")
        core = ActiveMap.from_scenario(paper_scenario, MapConfig(spat_timeout_s=spat_timeout_s))
        service = ActiveMapService(
            session,
            core,
            store,
            site=SITE,
            instance=INSTANCE,
            tick_s=0.05,
            friction_interval_s=friction_interval_s,
        )
        runner = BackgroundService(service.run, "activemap").start()
        handle = RunningMap(service, runner, session, store)
        running.append(handle)
        assert service.ready.wait(TIMEOUT_S)
        alive = keys.ALIVE_SERVICE.key(site=SITE, service="activemap", instance=INSTANCE)

        def token_seen() -> bool:
            replies = client.session.liveliness().get(alive, timeout=1.0)
            return any(r.ok is not None for r in replies)

        wait_until(token_seen)
        for pattern in (keys.SPAT_INGEST, keys.LIMIT_INGEST, keys.VEHICLE_TYRE, keys.VEHICLE_GPS):
            client.wait_matching(pattern.wildcard(site=SITE).replace("*", "x"))
        return handle

    yield start
    for handle in running:
        if handle.runner.running:
            handle.stop()
