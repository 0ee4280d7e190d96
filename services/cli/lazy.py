"""A click group whose subcommands are named in a registry and imported on first use.

Serves `tla` (`services.cli.COMMANDS`) and `tla bench` (`services.cli.bench.BENCHMARKS`), so
`--help` stays fast and a command imports only what it needs.
"""

import importlib
from collections.abc import Mapping
from typing import Any

import click


class LazyGroup(click.Group):
    """A click group whose subcommands are the entries of `registry`, imported lazily.

    `registry` maps a command name to ``"module.path:click_object"``; the module is imported when
    the command is first invoked or looked up, and the object must be a `click.Command`.
    """

    def __init__(self, *args: Any, registry: Mapping[str, str], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.registry = registry

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(self.registry)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = self.registry.get(cmd_name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        command = getattr(importlib.import_module(module_name), attr)
        if not isinstance(command, click.Command):
            raise TypeError(f"{target} is not a click command")
        return command
