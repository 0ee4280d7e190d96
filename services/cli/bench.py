"""`tla bench ...`: benchmarks that print numbers (speed is measured here, never asserted).

Each subcommand lives in its own module and is imported on first use. To add one, add ONE line
to `BENCHMARKS`: ``"name": "module.path:click_command"``.
"""

import click

from services.cli.lazy import LazyGroup

BENCHMARKS: dict[str, str] = {
    "e2e": "services.advisory.bench_e2e:e2e",
    "hmi": "hmi.bench:hmi",
    "lockstep": "simulator.lockstep_bench:lockstep",
    "mtla": "services.advisory.bench:mtla",
    "nmpc": "services.advisory.nmpc_bench:nmpc",
    "scenario": "simulator.bench:scenario",
    "sweep": "simulator.bench:sweep",
}


@click.group(cls=LazyGroup, registry=BENCHMARKS)
def bench() -> None:
    """Benchmarks (one JSON object each with --json)."""
