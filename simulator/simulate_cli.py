"""`tla simulate`: publish a scenario in (scaled) real time on Zenoh (see `simulator.live`).

    tla simulate [--scenario FILE] [--speed X] [--driver mtla|baseline|nmpc] [--loop]
                 [--site S] [--seed N] [--dt S] [--instance ID]
                 [--connect EP] [--listen EP] [--zenoh-config FILE] [--mode M] [--multicast]

The default scenario is the paper's road. It needs an active map (`tla activemap --map FILE`)
and, for advised drivers, an advisory service (`tla advisory --mode mtla|nmpc`) on the same
site: join them with `--connect` or `--listen`. Arguments are checked before anything starts
(exit code 2 naming the option). SIGINT and SIGTERM stop it cleanly (exit 0); without `--loop`
it also ends, with exit 0, when the scenario is over.
"""

import logging
from pathlib import Path

import click

from services.common.cli_options import (
    check_cli_id,
    dt_option,
    load_map,
    open_session,
    scenario_option,
    seed_option,
    site_option,
)
from services.common.runner import run_until_signalled
from services.common.zenoh_setup import ZenohSettings, zenoh_options
from simulator.live import LiveConfig, Simulation

log = logging.getLogger("tla.simulator")


@click.command()
@scenario_option
@click.option(
    "--speed",
    type=click.FloatRange(min=0.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Simulated seconds per wall second (2: twice real time).",
)
@click.option(
    "--driver",
    type=click.Choice(["mtla", "baseline", "nmpc"]),
    default="mtla",
    show_default=True,
    help="Driver of every vehicle; mtla and nmpc follow the advisories they receive.",
)
@click.option("--loop", is_flag=True, help="Start the scenario again when it is over.")
@site_option()
@seed_option
@dt_option("Control step, simulated s.")
@click.option("--instance", default="sim", show_default=True, help="Instance id.")
@zenoh_options
def simulate(
    *,
    scenario_file: Path,
    speed: float,
    driver: str,
    loop: bool,
    site: str,
    seed: int,
    dt_s: float,
    instance: str,
    zenoh_settings: ZenohSettings,
) -> None:
    """Publish a scenario's SPaT and vehicles in real time; advised drivers follow the advice."""
    site = check_cli_id(site, "--site")
    instance = check_cli_id(instance, "--instance")
    scenario = load_map(scenario_file, "--scenario")
    config = LiveConfig(
        site=site, driver=driver, speed=speed, loop=loop, dt_s=dt_s, seed=seed, instance=instance
    )
    if not (zenoh_settings.connect or zenoh_settings.listen or zenoh_settings.zenoh_config):
        log.warning(
            "no --connect, --listen or --zenoh-config: only this process will see the simulation"
        )
    session = open_session(zenoh_settings)
    with session:
        run_until_signalled(Simulation(session, scenario, config).run)


__all__ = ["simulate"]
