"""Fixtures of the browser tests: Debian's Chromium driven by Playwright, an HMI fed over real
Zenoh, and vehicles publishing like the advisory service would.

Chromium is found through `TLA_CHROMIUM` (default /usr/bin/chromium, see `hmi.browser`); the
tests skip only when no Chromium exists at all. `hmi_site` yields an `hmi.testing.HmiSite`:
today an in-process HMI (`LiveHmi`); a `tla demo` fixture can yield the same thing later.
"""

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, sync_playwright

from hmi.browser import chromium_path, launch
from hmi.sample_data import CorridorSample
from hmi.testing import HmiSite, LiveHmi, LiveVehicle, SimClock
from services.contract.scenario import Scenario


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """Chromium for one test module. Not session-wide: Playwright's sync API keeps an asyncio
    loop running in the main thread while it is open, and later tests' `asyncio.run` fail."""
    path = chromium_path()
    if path is None:
        pytest.skip(
            "no Chromium found (TLA_CHROMIUM unset, no /usr/bin/chromium, none on PATH): "
            "apt-get install chromium to run the browser tests"
        )
    with sync_playwright() as pw:
        b = launch(pw, path)
        yield b
        b.close()


@pytest.fixture(scope="module")
def hmi_site() -> Iterator[HmiSite]:
    with LiveHmi() as site:
        yield site


@pytest.fixture(scope="module")
def site_clock() -> SimClock:
    """One simulated site clock for the module, starting at 15 s (far from UNIX time)."""
    return SimClock(15.0)


@pytest.fixture(scope="module")
def corridor(paper_scenario: Scenario) -> CorridorSample:
    return CorridorSample(paper_scenario)


@pytest.fixture
def vehicle(
    request: pytest.FixtureRequest,
    hmi_site: HmiSite,
    corridor: CorridorSample,
    site_clock: SimClock,
) -> Iterator[LiveVehicle]:
    """A vehicle named after the test, publishing until the test ends."""
    vid = request.node.name.removeprefix("test_")[:40].replace("[", "-").replace("]", "")
    v = LiveVehicle(hmi_site, corridor, site_clock, vid)
    yield v
    v.stop()


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1024, "height": 768})
    pg = context.new_page()
    yield pg
    context.close()
