"""Regenerate the HMI screenshots in `docs/img/` (PNG), from scripted data over real Zenoh.

    python -m hmi.screenshots [--out docs/img]

Starts an HMI (`hmi.testing.LiveHmi`), replays 100 s of the paper corridor with five scripted
vehicles (`hmi.testing.Feeder`: one speeding up, one slowing down with an NMPC-like profile,
one keeping its speed, one without advice, one that stops publishing) and captures each view
with Debian's Chromium.
"""

import argparse
import logging
import time
from pathlib import Path

from playwright.sync_api import Page, sync_playwright

from hmi.browser import launch
from hmi.sample_data import CorridorSample, ScriptedDrive
from hmi.testing import Feeder, LiveHmi, ScriptedVehicle
from scenarios import PAPER_CORRIDOR
from services.contract.scenario import load_scenario

log = logging.getLogger("hmi.screenshots")

T_NOW = 100.0
"""Site time of the pictures, s (simulated: the scenario starts at 0)."""

SHOTS = (
    # (file, path, viewport width, height)
    ("operator.png", "/", 1440, 900),
    ("driver-green.png", "/vehicle/ego", 1024, 768),
    ("driver-red.png", "/vehicle/v2", 1024, 768),
    ("driver-phone.png", "/vehicle/ego", 390, 844),
    ("driver-no-advice.png", "/vehicle/v4", 1024, 768),
    ("driver-stale.png", "/vehicle/v5", 1024, 768),
)
STALE = "/vehicle/v5"
"""A vehicle whose publications stopped just before T_NOW."""


def _settle(page: Page, path: str) -> None:
    if path == "/":
        page.wait_for_function(
            "document.querySelector('tla-time-space').dataset.vehicles >= 3", timeout=10_000
        )
    else:
        stale = "true" if path == STALE else "false"
        page.wait_for_selector(f"body[data-stale='{stale}']", timeout=10_000)
    page.wait_for_timeout(600)


def take(out: Path) -> list[Path]:
    """Capture every view into `out`; return the files written."""
    out.mkdir(parents=True, exist_ok=True)
    sample = CorridorSample(load_scenario(PAPER_CORRIDOR))
    drive = ScriptedDrive(length_m=sample.road.length_m)
    vehicles = [
        ScriptedVehicle("ego", drive, enter_at_s=T_NOW - 4.0),
        ScriptedVehicle("v2", drive, enter_at_s=T_NOW - 55.0, with_profile=True),
        ScriptedVehicle("v3", drive, enter_at_s=T_NOW - 100.0),
        ScriptedVehicle("v4", drive, enter_at_s=T_NOW - 30.0, reason="no-feasible"),
        ScriptedVehicle("v5", drive, enter_at_s=T_NOW - 40.0, silent_from_s=T_NOW - 1.0),
    ]
    written = []
    with LiveHmi() as site:
        feeder = Feeder(site.session, site.site, sample, vehicles)
        time.sleep(0.3)  # let the HMI's subscriptions reach the publishing peer
        feeder.replay(T_NOW)
        feeder.start(T_NOW)
        try:
            with sync_playwright() as pw:
                browser = launch(pw)
                for name, path, width, height in SHOTS:
                    page = browser.new_page(viewport={"width": width, "height": height})
                    page.goto(site.base_url + path)
                    _settle(page, path)
                    target = out / name
                    page.screenshot(path=str(target))
                    written.append(target)
                    log.info("wrote %s", target)
                    page.close()
                browser.close()
        finally:
            feeder.stop()
    return written


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="output folder")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("uvicorn.access").setLevel(logging.WARNING)
    take(args.out)


if __name__ == "__main__":
    main()
