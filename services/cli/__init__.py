"""The `tla` command line. Subcommands live in their own modules and load on first use, so
`tla --help` stays fast and a service imports only what it needs.

To add a command, add one line to `COMMANDS`: ``"name": "module.path:click_object"``.
"""

import logging
import os
from typing import Any

import click

from services.cli.lazy import LazyGroup

COMMANDS: dict[str, str] = {
    "scenario": "simulator.cli:scenario",
    "schema": "services.cli.schema:schema",
    "activemap": "services.activemap.main:activemap",
    "demo": "services.cli.demo:demo",
    "advisory": "services.advisory.main:advisory",
    "advise": "services.advisory.cli:advise",
    "bench": "services.cli.bench:bench",
    "hmi": "hmi.main:hmi",
    "health": "services.cli.health:health",
    "simulate": "simulator.simulate_cli:simulate",
    "status": "services.cli.status:status",
}


@click.group(
    cls=LazyGroup, registry=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]}
)
@click.option(
    "--log-level",
    default=lambda: os.environ.get("TLA_LOG_LEVEL", "INFO"),
    type=click.Choice(["DEBUG", "INFO", "WARNING", "ERROR"], case_sensitive=False),
    help="Logging level (env TLA_LOG_LEVEL).",
)
@click.version_option(package_name="tla-edge")
def cli(log_level: str) -> None:
    """tla-edge: connected traffic-light guidance at the edge (Zenoh, MTLA, NMPC)."""
    logging.basicConfig(
        level=log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )


def main(argv: list[str] | None = None) -> Any:
    """Console-script entry point."""
    return cli.main(args=argv, prog_name="tla")
