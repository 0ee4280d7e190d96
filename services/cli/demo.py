"""`tla demo`: the whole product in one process, on the paper's road by default.

    tla demo [--scenario FILE] [--mode mtla|nmpc] [--speed X] [--listen EP] [--http HOST:PORT]
             [--site S]

One embedded Zenoh peer session, listening on `tcp/127.0.0.1:7447` by default (multicast off),
shared by:
- the active map (`services.activemap`, database in memory: a demo leaves no files behind);
- the advisory service (`services.advisory`, `--mode mtla|nmpc`);
- the simulator (`simulator.live`) looping the scenario in (scaled) real time with its
  vehicles (the paper's `ego`), publishing SPaT and vehicle samples and following the advice;
- the HMI (`hmi`) on `--http` (default `127.0.0.1:8000`): `/` operator view, `/vehicle/ego`.

Outside clients join through the listen endpoint (`--connect tcp/127.0.0.1:7447`) and get advice
for their own vehicles. Everything is checked before anything starts (exit code 2 naming the
option); Ctrl-C (SIGINT) or SIGTERM stops everything cleanly with exit code 0.
"""

import asyncio
import contextlib
import logging
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

import click
import zenoh

from services.activemap.core import ActiveMap, MapConfig
from services.activemap.service import ActiveMapService
from services.activemap.store import MEMORY, MapStore
from services.advisory.engine import EngineConfig
from services.advisory.service import AdvisoryService
from services.common.cli_options import (
    check_cli_id,
    default_instance,
    load_map,
    open_session,
    scenario_option,
    site_option,
)
from services.common.runner import run_until_signalled
from services.common.zenoh_setup import ZenohSettings
from services.contract.scenario import Scenario

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
DEFAULT_HTTP = "127.0.0.1:8000"

log = logging.getLogger("tla.demo")

Part = Callable[[asyncio.Event], Coroutine[Any, Any, None]]


def _http_address(value: str) -> tuple[str, int]:
    from hmi.settings import parse_host_port  # noqa: PLC0415 (the HMI loads only when used)

    try:
        return parse_host_port(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="'--http'") from exc


async def _run_parts(parts: dict[str, Part], stop: asyncio.Event) -> None:
    """Run every part until `stop`; if one fails, stop the others and re-raise."""
    tasks: dict[asyncio.Task[None], str] = {
        asyncio.create_task(part(stop), name=name): name for name, part in parts.items()
    }
    stopper = asyncio.create_task(stop.wait())
    done, _ = await asyncio.wait([*tasks, stopper], return_when=asyncio.FIRST_COMPLETED)
    failed = [t for t in tasks if t in done and t.exception() is not None]
    stop.set()
    results = await asyncio.gather(*tasks, return_exceptions=True)
    stopper.cancel()
    for task in failed:
        exc = task.exception()
        assert exc is not None
        raise click.ClickException(f"{tasks[task]} failed: {type(exc).__name__}: {exc}")
    for name, result in zip(tasks.values(), results, strict=True):
        if isinstance(result, BaseException) and not isinstance(result, asyncio.CancelledError):
            log.error("%s ended with %r", name, result)


def _hmi_part(session: zenoh.Session, site: str, host: str, port: int) -> Part:
    from hmi.app import create_app  # noqa: PLC0415
    from hmi.server import HmiThread  # noqa: PLC0415
    from hmi.settings import HmiSettings  # noqa: PLC0415

    settings = HmiSettings(site=site, http=f"{host}:{port}")
    try:
        thread = HmiThread(create_app(settings, session=session), host, port)
    except OSError as exc:  # the port is taken, or the host is not ours
        raise click.BadParameter(
            f"cannot serve HTTP on {host}:{port}: {exc.strerror or exc}", param_hint="'--http'"
        ) from exc

    async def run(stop: asyncio.Event) -> None:
        await asyncio.to_thread(thread.start)
        log.info("HMI: %s/ (operator view), %s/vehicle/ego (driver view)", thread.url, thread.url)
        try:
            await stop.wait()
        finally:
            await asyncio.to_thread(thread.stop)

    return run


def _simulator_part(
    session: zenoh.Session, scenario: Scenario, site: str, speed: float, driver: str
) -> Part:
    from simulator.live import LiveConfig, Simulation  # noqa: PLC0415

    config = LiveConfig(
        site=site, driver=driver, speed=speed, loop=True, instance=default_instance()
    )
    return Simulation(session, scenario, config).run


def run_demo(
    scenario: Scenario,
    settings: ZenohSettings,
    *,
    site: str,
    mode: str,
    speed: float,
    http: tuple[str, int] | None,
) -> None:
    """Open the embedded session and run every part until SIGINT/SIGTERM."""
    instance = default_instance()
    session = open_session(settings)
    with session, contextlib.closing(MapStore(MEMORY)) as store:
        activemap = ActiveMapService(
            session,
            ActiveMap.from_scenario(scenario, MapConfig()),
            store,
            site=site,
            instance=instance,
        )
        advisory = AdvisoryService(
            session, site=site, instance=instance, config=EngineConfig(mode=mode)
        )
        parts: dict[str, Part] = {"active map": activemap.run, "advisory": advisory.run}
        parts["simulator"] = _simulator_part(session, scenario, site, speed, mode)
        if http is not None:
            parts["hmi"] = _hmi_part(session, site, *http)
        log.info(
            "tla demo: scenario %s, site %s, mode %s, speed x%g; Zenoh listening on %s "
            "(join with --connect %s); Ctrl-C stops",
            scenario.name,
            site,
            mode,
            speed,
            ", ".join(settings.listen) or "-",
            settings.listen[0] if settings.listen else "-",
        )

        async def main(stop: asyncio.Event) -> None:
            await _run_parts(parts, stop)

        run_until_signalled(main)
    log.info("tla demo stopped")


@click.command()
@scenario_option
@click.option(
    "--mode",
    "advice_mode",
    type=click.Choice(["mtla", "nmpc"]),
    default="mtla",
    show_default=True,
    help="Advice: the non-optimal MTLA or the optimal NMPC.",
)
@click.option(
    "--speed",
    type=click.FloatRange(min=0.1, max=100.0),
    default=1.0,
    show_default=True,
    help="Simulated seconds per wall-clock second.",
)
@click.option(
    "--listen",
    multiple=True,
    metavar="EP",
    default=(DEFAULT_LISTEN,),
    show_default=True,
    help="Zenoh endpoint to listen on (repeatable).",
)
@click.option(
    "--http",
    default=DEFAULT_HTTP,
    show_default=True,
    metavar="HOST:PORT",
    help="Where the HMI serves HTTP; 'off' for no HMI.",
)
@site_option()
def demo(
    *,
    scenario_file: Path,
    advice_mode: str,
    speed: float,
    listen: tuple[str, ...],
    http: str,
    site: str,
) -> None:
    """Run the whole product in one process until Ctrl-C."""
    site = check_cli_id(site, "--site")
    scenario = load_map(scenario_file, "--scenario")
    http_address = None if http == "off" else _http_address(http)
    try:
        settings = ZenohSettings(listen=list(listen))
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="'--listen'") from exc
    run_demo(scenario, settings, site=site, mode=advice_mode, speed=speed, http=http_address)
