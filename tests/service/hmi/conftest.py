"""Fixtures of the HMI API tests: a live HMI fed over real Zenoh (loopback, multicast off).

`hmi_site` yields an `hmi.testing.HmiSite` (base URL, a Zenoh session to publish with, the site
id, restart). Today it is an HMI started in-process (`LiveHmi`); once `tla demo` exists, a
fixture yielding the demo's URL and a session connected to its Zenoh endpoint fits the same slot.
"""

from collections.abc import Iterator

import pytest

from hmi.sample_data import CorridorSample
from hmi.testing import HmiSite, LiveHmi
from services.contract.scenario import Scenario


@pytest.fixture(scope="module")
def hmi_site() -> Iterator[HmiSite]:
    with LiveHmi(stats_period_s=0.3) as site:
        yield site


@pytest.fixture(scope="module")
def corridor(paper_scenario: Scenario) -> CorridorSample:
    return CorridorSample(paper_scenario)
