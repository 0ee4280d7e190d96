"""Click options and argument checks shared by the `tla` commands.

Each check raises `click.BadParameter` naming the option (exit code 2) or `click.ClickException`
(exit code 1), so every command refuses bad input the same way before anything starts.
"""

import os
import re
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click
import zenoh

from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import InvalidIdError, check_id, keys
from services.contract.scenario import Scenario, ScenarioError, load_scenario

F = TypeVar("F", bound=Callable[..., Any])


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


def site_option(help: str = "Edge site id.") -> Callable[[F], F]:
    """`--site ID` (default `keys.DEFAULT_SITE`); check it with `check_cli_id`."""
    return click.option("--site", default=keys.DEFAULT_SITE, show_default=True, help=help)


def instance_option(func: F) -> F:
    """`--instance ID` of a service (default None: `instance_id` makes it `<host>-<pid>`)."""
    return click.option("--instance", default=None, help="Instance id (default: <host>-<pid>).")(
        func
    )


def instance_id(value: str | None) -> str:
    """The checked instance id of `--instance` (or `<host>-<pid>` when not given)."""
    return check_cli_id(value or default_instance(), "--instance")


def scenario_option(func: F) -> F:
    """`--scenario FILE` (default: the paper's corridor, `scenarios.PAPER_CORRIDOR`); the command
    receives `scenario_file`; load it with `load_map(path, "--scenario")`."""
    from scenarios import PAPER_CORRIDOR  # noqa: PLC0415 (keeps this module's imports light)

    return click.option(
        "--scenario",
        "scenario_file",
        type=click.Path(dir_okay=False, path_type=Path),
        default=PAPER_CORRIDOR,
        show_default="the paper's corridor",
        help="Scenario file.",
    )(func)


def seed_option(func: F) -> F:
    """`--seed N` (default 0): the random seed of a simulation."""
    return click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")(func)


def dt_option(help: str = "Control step, s.") -> Callable[[F], F]:
    """`--dt S` passed as `dt_s`: a simulation's control step, in (0, 1] s (default 0.1)."""
    return click.option(
        "--dt",
        "dt_s",
        type=click.FloatRange(min=0.0, max=1.0, min_open=True),
        default=0.1,
        show_default=True,
        help=help,
    )


def rate_option(flag: str, default: float, help: str) -> Callable[[F], F]:
    """`flag HZ`: a positive rate, Hz."""
    return click.option(
        flag,
        type=click.FloatRange(min=0.0, min_open=True),
        default=default,
        show_default=True,
        help=help,
    )
