"""`tla advisory`: the per-vehicle advisory service on Zenoh (see `service`).

    tla advisory [--mode mtla|nmpc] [--site demo] [--shard k/N] [--workers N]
                 [--spat-timeout S] [--vehicle-timeout S] [--instance ID]
                 [--connect EP] [--listen EP] [--zenoh-config FILE] [--zenoh-mode M] [--multicast]

Arguments are checked before anything starts (exit code 2 naming the option). SIGINT and
SIGTERM stop it cleanly (exit 0). Counters: `get tla/{site}/stats/advisory/{instance}`.
"""

import logging

import click

from services.advisory.engine import EngineConfig
from services.advisory.service import DEFAULT_VEHICLE_TIMEOUT_S, SERVICE, AdvisoryService
from services.advisory.sharding import Shard
from services.advisory.site_map import DEFAULT_SPAT_TIMEOUT_S
from services.common.cli_options import (
    check_cli_id,
    instance_id,
    instance_option,
    open_session,
    site_option,
)
from services.common.runner import run_until_signalled
from services.common.zenoh_setup import ZenohSettings, zenoh_options

log = logging.getLogger("tla.advisory")


def parse_shard(ctx: click.Context, param: click.Parameter, value: str) -> Shard:
    """click callback: `k/N` as a Shard."""
    try:
        return Shard.parse(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from exc


@click.command()
@click.option(
    "--mode",
    "advice_mode",
    type=click.Choice(["mtla", "nmpc"]),
    default="mtla",
    show_default=True,
    help="Non-optimal MTLA, or the optimal NMPC on top of it.",
)
@site_option()
@click.option(
    "--shard",
    default="0/1",
    show_default=True,
    callback=parse_shard,
    help="Serve only vehicles with crc32(id) mod N == k.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=0),
    default=1,
    show_default=True,
    help="Worker threads (0: decide on the intake thread, no hand-off).",
)
@click.option(
    "--spat-timeout",
    type=click.FloatRange(min=0.0, min_open=True),
    default=DEFAULT_SPAT_TIMEOUT_S,
    show_default=True,
    help="A signal whose SPaT is older than this (vs the sample time) is stale, s.",
)
@click.option(
    "--vehicle-timeout",
    type=click.FloatRange(min=0.0, min_open=True),
    default=DEFAULT_VEHICLE_TIMEOUT_S,
    show_default=True,
    help="Drop a vehicle's actor after this much silence (wall clock), s.",
)
@instance_option
@zenoh_options(mode_alias=False)
def advisory(
    *,
    advice_mode: str,
    site: str,
    shard: Shard,
    workers: int,
    spat_timeout: float,
    vehicle_timeout: float,
    instance: str | None,
    zenoh_settings: ZenohSettings,
) -> None:
    """Serve MTLA/NMPC advice for every vehicle of a site on Zenoh."""
    site = check_cli_id(site, "--site")
    instance = instance_id(instance)
    session = open_session(zenoh_settings)
    with session:
        service = AdvisoryService(
            session,
            site=site,
            instance=instance,
            config=EngineConfig(mode=advice_mode),
            shard=shard,
            workers=workers,
            spat_timeout_s=spat_timeout,
            vehicle_timeout_s=vehicle_timeout,
        )
        run_until_signalled(service.run)


__all__ = ["SERVICE", "advisory"]
