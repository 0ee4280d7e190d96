"""Launching Debian's Chromium with Playwright (never `playwright install`).

The executable comes from `TLA_CHROMIUM` (default `/usr/bin/chromium`). The flags keep a
headless Chromium off the network: without the background-networking ones its connections
fail on machines without internet.
"""

import os
import shutil
from pathlib import Path

from playwright.sync_api import Browser, Playwright

DEFAULT_CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def chromium_path() -> str | None:
    """The Chromium to use: `TLA_CHROMIUM`, else /usr/bin/chromium, else `chromium` on PATH;
    None when there is none. A `TLA_CHROMIUM` naming no file is an error (FileNotFoundError),
    not "no Chromium"."""
    configured = os.environ.get("TLA_CHROMIUM")
    if configured:
        if not Path(configured).is_file():
            raise FileNotFoundError(f"TLA_CHROMIUM={configured!r} is not a file")
        return configured
    if Path(DEFAULT_CHROMIUM).is_file():
        return DEFAULT_CHROMIUM
    return shutil.which("chromium") or shutil.which("chromium-browser")


def launch(playwright: Playwright, executable: str | None = None) -> Browser:
    """A headless Chromium; raise FileNotFoundError if none is installed."""
    path = executable or chromium_path()
    if path is None:
        raise FileNotFoundError(
            "no Chromium: install Debian's (apt-get install chromium) or set TLA_CHROMIUM"
        )
    return playwright.chromium.launch(executable_path=path, args=list(CHROMIUM_ARGS))
