"""`tla hmi`: serve the browser HMI of one site over HTTP, fed from the Zenoh key space.

    tla hmi [--http HOST:PORT] [--site SITE] [--connect EP] [--listen EP] [--mode M] ...

Wires the settings, the app (`hmi.app.create_app`, which opens the Zenoh session) and uvicorn;
stops cleanly on SIGINT/SIGTERM.
"""

import logging
import signal
from types import FrameType

import click
from pydantic import ValidationError

from hmi.app import create_app
from hmi.server import uvicorn_server
from hmi.settings import HmiSettings
from services.common.zenoh_setup import ZenohSettings, zenoh_options

log = logging.getLogger(__name__)


@click.command()
@click.option(
    "--http",
    default=None,
    metavar="HOST:PORT",
    help="Address to serve HTTP on (default 127.0.0.1:8000, env TLA_HMI_HTTP).",
)
@click.option("--site", default=None, help="Site id to show (default demo, env TLA_SITE).")
@zenoh_options
def hmi(http: str | None, site: str | None, zenoh_settings: ZenohSettings) -> None:
    """Browser HMI: driver view /vehicle/{id}, operator view /, REST /api, /metrics."""
    overrides: dict[str, object] = {"zenoh": zenoh_settings}
    if http is not None:
        overrides["http"] = http
    if site is not None:
        overrides["site"] = site
    try:
        settings = HmiSettings.model_validate(overrides)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise click.BadParameter(f"{where}: {first['msg']}") from exc
    app = create_app(settings)
    log.info("HMI of site %s on http://%s:%d", settings.site, settings.host, settings.port)
    server = uvicorn_server(app, settings.host, settings.port)
    # uvicorn handles SIGINT/SIGTERM while serving, then restores the previous handlers and
    # raises the signal again: with these the process then ends normally (exit 0).
    previous = {sig: signal.signal(sig, _stopped) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _stopped(signum: int, frame: FrameType | None) -> None:
    log.info("HMI stopped (%s)", signal.Signals(signum).name)
