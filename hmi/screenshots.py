"""Regenerate the HMI screenshots in `docs/img/` (PNG) with Debian's Chromium.

    python -m hmi.screenshots [--out docs/img]                 # scripted data (every picture)
    python -m hmi.screenshots --from-demo [--speed 4]          # starts `tla demo` itself
    python -m hmi.screenshots --url http://127.0.0.1:8000      # a `tla demo` already running

Scripted (default): starts an HMI (`hmi.testing.LiveHmi`), replays 100 s of the paper corridor
with five scripted vehicles (`hmi.testing.Feeder`: one speeding up, one slowing down with an
NMPC-like profile, one keeping its speed, one without advice, one that stops publishing) and
captures each view (`SHOTS`).

From the demo (`--from-demo`, `--url`): the real active map, advisory and simulator on the
paper's road. The driver view of `ego` and the operator view stay open and are captured when
the demo gets there (`DEMO_SHOTS`, read from `/api/vehicles/ego`): the driver view green (and on
a phone) while ego speeds up for TL2 before TL1 (MTLA: 0.1-24.5 s of each loop, s < 300 m), red
while it slows down for TL3 (44.2-86.9 s, 561-1001 m), and the operator view mid-run while it
slows down in the second loop (from 150 s: the diagram's past is then all data). From a fresh
demo at speed 4 that takes about 55 s. The pictures of states the demo does not reach (no
advice, stale data) come from the scripted mode only.
"""

import argparse
import json
import logging
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from playwright.sync_api import Browser, Page, sync_playwright

from hmi.browser import launch
from hmi.demo_process import DemoProcess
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
    """Capture every view from scripted data into `out`; return the files written."""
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


@dataclass(frozen=True)
class DemoShot:
    """Pictures taken when ego's advisory shows `warning` between `from_m` and `to_m`, once
    the site clock is at `after_s` or later."""

    warning: str
    from_m: float
    to_m: float
    files: tuple[str, ...]
    """Files written at that moment: each names a page of `DEMO_PAGES`."""
    after_s: float = 0.0


DEMO_PAGES = {
    # file: (path, viewport width, height)
    "driver-green.png": ("/vehicle/ego", 1024, 768),
    "driver-phone.png": ("/vehicle/ego", 390, 844),
    "driver-red.png": ("/vehicle/ego", 1024, 768),
    "operator.png": ("/", 1440, 900),
}
DEMO_SHOTS = (
    DemoShot("green", 100.0, 260.0, ("driver-green.png", "driver-phone.png")),
    DemoShot("red", 760.0, 960.0, ("driver-red.png",)),
    # In the second loop (it starts at 150 s) the diagram's 120 s of past are all site data,
    # with the first loop's trajectory at its left.
    DemoShot("red", 760.0, 960.0, ("operator.png",), after_s=150.0),
)
"""In the order the demo reaches them."""


def _get(base_url: str, path: str) -> Any:
    with urllib.request.urlopen(base_url + path, timeout=2.0) as response:
        return json.loads(response.read())


def _ego(base_url: str) -> tuple[str, float, float] | None:
    """ego's shown warning, abscissa (m) and the site time (s) from the HMI's REST API, None
    if unknown."""
    try:
        view = _get(base_url, "/api/vehicles/ego")
        site_time = float(_get(base_url, "/api/map")["site_time"])
    except (urllib.error.URLError, OSError, ValueError, KeyError):
        return None
    if view.get("stale") or view.get("s_m") is None:
        return None
    return str(view["warning"]), float(view["s_m"]), site_time


def _wait_for(base_url: str, shot: DemoShot, deadline: float) -> tuple[str, float, float]:
    """Poll until ego shows `shot.warning` inside its stretch; TimeoutError at `deadline`."""
    while time.monotonic() < deadline:
        ego = _ego(base_url)
        if (
            ego is not None
            and ego[0] == shot.warning
            and shot.from_m <= ego[1] <= shot.to_m
            and ego[2] >= shot.after_s
        ):
            return ego
        time.sleep(0.05)
    raise TimeoutError(
        f"ego never showed {shot.warning} between {shot.from_m} and {shot.to_m} m "
        f"after {shot.after_s} s in time"
    )


def take_from_demo(base_url: str, out: Path, timeout_s: float = 300.0) -> list[Path]:
    """Capture `DEMO_SHOTS` from the demo at `base_url` into `out`; return the files written.
    Waits at most `timeout_s` (wall time) for all of them: on a running demo up to a loop."""
    out.mkdir(parents=True, exist_ok=True)
    deadline = time.monotonic() + timeout_s
    written = []
    with sync_playwright() as pw:
        browser = launch(pw)
        pages = _open_demo_pages(browser, base_url)
        for shot in DEMO_SHOTS:
            _, s_m, site_time = _wait_for(base_url, shot, deadline)
            log.info("ego %s at s = %.0f m, t = %.1f s", shot.warning, s_m, site_time)
            for name in shot.files:
                page = pages[name]
                if DEMO_PAGES[name][0] != "/":
                    page.wait_for_selector(
                        f"tla-warning[data-warning='{shot.warning}']", timeout=10_000
                    )
                target = out / name
                page.screenshot(path=str(target))
                written.append(target)
                log.info("wrote %s", target)
        browser.close()
    return written


def _open_demo_pages(browser: Browser, base_url: str) -> dict[str, Page]:
    """One live page per `DEMO_PAGES` file, waiting until each has data."""
    pages = {}
    for name, (path, width, height) in DEMO_PAGES.items():
        page = browser.new_page(viewport={"width": width, "height": height})
        page.goto(base_url + path)
        if path == "/":
            page.wait_for_function(
                "document.querySelector('tla-time-space').dataset.signals >= 1", timeout=20_000
            )
        pages[name] = page
    return pages


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="output folder")
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--from-demo", action="store_true", help="start `tla demo` and capture it live"
    )
    source.add_argument("--url", help="base URL of a running `tla demo`'s HMI")
    parser.add_argument(
        "--speed", type=float, default=4.0, help="--from-demo: simulated s per wall s"
    )
    parser.add_argument(
        "--timeout", type=float, default=300.0, help="demo modes: most wall time to wait, s"
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("uvicorn.access").setLevel(logging.WARNING)
    if args.url:
        take_from_demo(args.url.rstrip("/"), args.out, args.timeout)
    elif args.from_demo:
        with DemoProcess(speed=args.speed) as demo:
            take_from_demo(demo.base_url, args.out, args.timeout)
        if demo.returncode != 0:
            raise SystemExit(f"tla demo exited with {demo.returncode}:\n{demo.output}")
    else:
        take(args.out)


if __name__ == "__main__":
    main()
