"""`tla activemap`: serve the active map of a scenario's road on Zenoh (see `service`).

    tla activemap --map FILE [--db PATH] [--site demo] [--spat-timeout 2.0] [--instance ID]
                  [--connect EP] [--listen EP] [--zenoh-config FILE] [--mode M] [--multicast]

Everything is checked before anything starts: a bad scenario file, id or database is refused
with a message naming it (exit code 2, or 1 if the Zenoh session cannot open). SIGINT and
SIGTERM stop the service cleanly (exit code 0). Counters: `get tla/{site}/stats/activemap/{id}`.
"""

import logging
from pathlib import Path

import click

from services.activemap.core import DEFAULT_SPAT_TIMEOUT_S, ActiveMap, MapConfig
from services.activemap.service import SERVICE, ActiveMapService
from services.activemap.store import MapStore, StoreError, default_db_path
from services.common.cli_options import (
    check_cli_id,
    instance_id,
    instance_option,
    load_map,
    open_session,
    site_option,
)
from services.common.runner import run_until_signalled
from services.common.zenoh_setup import ZenohSettings, zenoh_options
from services.contract.scenario import Scenario

log = logging.getLogger("tla.activemap")


def open_store(path: str | Path) -> MapStore:
    """The database at `path`, or `click.BadParameter`."""
    try:
        return MapStore(path)
    except StoreError as exc:
        raise click.BadParameter(str(exc), param_hint="'--db'") from exc


def run_activemap(
    scenario: Scenario,
    store: MapStore,
    settings: ZenohSettings,
    *,
    site: str,
    instance: str,
    config: MapConfig,
) -> None:
    """Open the Zenoh session and serve until SIGINT/SIGTERM; closes the store and session."""
    try:
        core = ActiveMap.from_scenario(scenario, config)
        session = open_session(settings)
        with session:
            log.info(
                "Zenoh session %s (mode %s, listen %s, connect %s); map of %s from %s",
                session.info.zid(),
                settings.mode,
                ", ".join(settings.listen) or "-",
                ", ".join(settings.connect) or "-",
                site,
                scenario.name,
            )
            service = ActiveMapService(session, core, store, site=site, instance=instance)
            run_until_signalled(service.run)
    finally:
        store.close()


@click.command()
@click.option(
    "--map",
    "map_file",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Scenario file with the static road, signals and friction.",
)
@click.option("--db", default=None, help="SQLite database (default: user data dir).")
@site_option()
@click.option(
    "--spat-timeout",
    type=click.FloatRange(min=0.0, min_open=True),
    default=DEFAULT_SPAT_TIMEOUT_S,
    show_default=True,
    help="A signal is stale when its newest SPaT is older than this (message time), s.",
)
@instance_option
@zenoh_options
def activemap(
    *,
    map_file: Path,
    db: str | None,
    site: str,
    spat_timeout: float,
    instance: str | None,
    zenoh_settings: ZenohSettings,
) -> None:
    """Serve the active map (road, SPaT, friction, speed limits) of a scenario on Zenoh."""
    site = check_cli_id(site, "--site")
    instance = instance_id(instance)
    scenario = load_map(map_file)
    store = open_store(db if db is not None else default_db_path(site))
    run_activemap(
        scenario,
        store,
        zenoh_settings,
        site=site,
        instance=instance,
        config=MapConfig(spat_timeout_s=spat_timeout),
    )


__all__ = ["SERVICE", "activemap", "run_activemap"]
