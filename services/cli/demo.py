"""`tla demo`: the product in one process on the paper's road.

Until the advisory service, simulator and HMI land, it starts only the active map, on an
embedded Zenoh session listening on `tcp/127.0.0.1:7447`, and says so. Its database is in
memory: a demo leaves no files behind. SIGINT/SIGTERM stop it (exit code 0).
"""

import logging
from pathlib import Path

import click

from scenarios import PAPER_CORRIDOR
from services.activemap.core import MapConfig
from services.activemap.main import default_instance, load_map, run_activemap
from services.activemap.store import MEMORY, MapStore
from services.common.zenoh_setup import ZenohSettings
from services.contract import keys

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"

log = logging.getLogger("tla.demo")


@click.command()
@click.option(
    "--scenario",
    "scenario_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=PAPER_CORRIDOR,
    show_default="the paper's corridor",
    help="Scenario file.",
)
@click.option(
    "--listen",
    multiple=True,
    metavar="EP",
    default=(DEFAULT_LISTEN,),
    show_default=True,
    help="Zenoh endpoint to listen on (repeatable).",
)
def demo(scenario_file: Path, listen: tuple[str, ...]) -> None:
    """Run the demo (for now: only the active map) until Ctrl-C."""
    scenario = load_map(scenario_file, "--scenario")
    try:
        settings = ZenohSettings(listen=list(listen))
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="'--listen'") from exc
    site = keys.DEFAULT_SITE
    log.info(
        "tla demo: only the active map runs for now (advisory, simulator and HMI are not built "
        "yet) — scenario %s, site %s, Zenoh listening on %s; try a get on %s",
        scenario.name,
        site,
        ", ".join(listen),
        keys.map_all(site),
    )
    run_activemap(
        scenario,
        MapStore(MEMORY),
        settings,
        site=site,
        instance=default_instance(),
        config=MapConfig(),
    )
