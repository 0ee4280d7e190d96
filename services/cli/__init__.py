"""The `tla` command line. Subcommands live in their own modules and load on first use, so
`tla --help` stays fast and a service imports only what it needs.

To add a command, add one line to `COMMANDS`: ``"name": "module.path:click_object"``.
"""

import importlib
import logging
import os
from typing import Any

import click

COMMANDS: dict[str, str] = {
    "scenario": "simulator.cli:scenario",
    "schema": "services.cli.schema:schema",
    "activemap": "services.activemap.main:activemap",
    "demo": "services.cli.demo:demo",
    "advise": "services.advisory.cli:advise",
    "bench": "services.cli.bench:bench",
    "hmi": "hmi.main:hmi",
    "health": "services.cli.health:health",
    "simulate": "simulator.simulate_cli:simulate",
    "status": "services.cli.status:status",
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported when first invoked or listed."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        command = getattr(importlib.import_module(module_name), attr)
        if not isinstance(command, click.Command):
            raise TypeError(f"{target} is not a click command")
        return command


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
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
