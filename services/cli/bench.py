"""`tla bench ...`: benchmarks that print numbers (speed is measured here, never asserted).

Each subcommand lives in its own module and is imported on first use. To add one, add ONE line
to `BENCHMARKS`: ``"name": "module.path:click_command"``.
"""

import importlib

import click

BENCHMARKS: dict[str, str] = {
    "e2e": "services.advisory.bench_e2e:e2e",
    "hmi": "hmi.bench:hmi",
    "lockstep": "simulator.lockstep_bench:lockstep",
    "mtla": "services.advisory.bench:mtla",
    "nmpc": "services.advisory.nmpc_bench:nmpc",
    "scenario": "simulator.bench:scenario",
    "sweep": "simulator.bench:sweep",
}


class _LazyBenchGroup(click.Group):
    """A click group whose subcommands are the entries of `BENCHMARKS`, imported lazily."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(BENCHMARKS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = BENCHMARKS.get(cmd_name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        command = getattr(importlib.import_module(module_name), attr)
        if not isinstance(command, click.Command):
            raise TypeError(f"{target} is not a click command")
        return command


@click.group(cls=_LazyBenchGroup)
def bench() -> None:
    """Benchmarks (one JSON object each with --json)."""
