"""Argument checks shared by the `tla` commands.

Each check raises `click.BadParameter` naming the option (exit code 2) or `click.ClickException`
(exit code 1), so every command refuses bad input the same way before anything starts.
"""

import os
import re
import socket
from pathlib import Path

import click
import zenoh

from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import InvalidIdError, check_id
from services.contract.scenario import Scenario, ScenarioError, load_scenario


def default_instance() -> str:
    """`<host>-<pid>`, made a valid id."""
    host = re.sub(r"[^A-Za-z0-9_-]+", "-", socket.gethostname()).strip("-")[:60] or "host"
    return f"{host}-{os.getpid()}"


def check_cli_id(value: str, option: str) -> str:
    """`value` if it is a valid id, else `click.BadParameter` for `option`."""
    try:
        return check_id(value, option.lstrip("-") + " id")
    except InvalidIdError as exc:
        raise click.BadParameter(str(exc), param_hint=f"'{option}'") from exc


def load_map(path: Path, option: str = "--map") -> Scenario:
    """The scenario at `path`, or `click.BadParameter` (for `option`) naming what is wrong."""
    try:
        return load_scenario(path)
    except ScenarioError as exc:
        raise click.BadParameter(str(exc), param_hint=f"'{option}'") from exc


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """A Zenoh session opened with `settings`, or `click.ClickException` (exit code 1)."""
    try:
        return zenoh.open(build_config(settings))
    except zenoh.ZError as exc:
        raise click.ClickException(f"cannot open the Zenoh session: {exc}") from exc
