"""`tla health`: is a service alive on the key space? The probe of container health checks.

    tla health --service NAME [--instance ID] [--site demo] [--timeout 3.0]
               [--connect EP] [--zenoh-config FILE] [--mode M] ...

Opens a Zenoh session (the common flags and `TLA_*` variables, so inside a container it joins
the network the way the service does, with the same credentials) and asks for the liveliness
tokens `tla/{site}/alive/{service}/{instance}` — every instance when `--instance` is not
given. Exit status 0 iff at least one such token is visible within `--timeout` seconds (the
service has declared its subscribers and queryables: services declare the token last), 1 if
none is (or the session cannot open), 2 for a bad argument. `--service`, `--instance` and
`--site` also come from `TLA_HEALTH_SERVICE`, `TLA_HEALTH_INSTANCE` and `TLA_SITE`, so one
image-wide health check (`tla health`) serves every service a container may run.
"""

import logging

import click
import zenoh

from services.common.cli_options import check_cli_id
from services.common.zenoh_setup import ZenohSettings, build_config, zenoh_options
from services.contract import keys

log = logging.getLogger("tla.health")

DEFAULT_TIMEOUT_S = 3.0


def alive_instances(
    session: zenoh.Session, site: str, service: str, instance: str | None, timeout_s: float
) -> list[str]:
    """Instance ids of `service` whose liveliness token answers within `timeout_s` seconds."""
    selector = (
        keys.ALIVE_SERVICE.key(site=site, service=service, instance=instance)
        if instance is not None
        else keys.ALIVE_SERVICE.wildcard(site=site, service=service)
    )
    found: list[str] = []
    for reply in session.liveliness().get(selector, timeout=timeout_s):
        if reply.ok is None:
            continue
        key = str(reply.ok.key_expr)
        if keys.ALIVE_SERVICE.matches(key) and not keys.ALIVE_VEHICLE.matches(key):
            found.append(keys.ALIVE_SERVICE.parse(key)["instance"])
    return sorted(set(found))


@click.command()
@click.option(
    "--service",
    envvar="TLA_HEALTH_SERVICE",
    required=True,
    help="Service name (activemap, advisory, hmi, ...); env TLA_HEALTH_SERVICE.",
)
@click.option(
    "--instance",
    envvar="TLA_HEALTH_INSTANCE",
    default=None,
    help="Only this instance id (default: any); env TLA_HEALTH_INSTANCE.",
)
@click.option(
    "--site",
    envvar="TLA_SITE",
    default=keys.DEFAULT_SITE,
    show_default=True,
    help="Edge site id; env TLA_SITE.",
)
@click.option(
    "--timeout",
    "timeout_s",
    type=click.FloatRange(min=0.0, min_open=True),
    default=DEFAULT_TIMEOUT_S,
    show_default=True,
    help="How long to wait for the tokens, s.",
)
@zenoh_options
def health(
    *,
    service: str,
    instance: str | None,
    site: str,
    timeout_s: float,
    zenoh_settings: ZenohSettings,
) -> None:
    """Exit 0 iff a liveliness token tla/{site}/alive/{service}/* is visible."""
    site = check_cli_id(site, "--site")
    service = check_cli_id(service, "--service")
    if service == "vehicle":
        raise click.BadParameter(
            "'vehicle' tokens are vehicles, not services", param_hint="'--service'"
        )
    if instance is not None:
        instance = check_cli_id(instance, "--instance")
    try:
        session = zenoh.open(build_config(zenoh_settings))
    except zenoh.ZError as exc:
        click.echo(f"unhealthy: cannot open the Zenoh session: {exc}", err=True)
        raise SystemExit(1) from exc
    with session:
        found = alive_instances(session, site, service, instance, timeout_s)
    if not found:
        click.echo(
            f"unhealthy: no liveliness token on "
            f"tla/{site}/alive/{service}/{instance or '*'} within {timeout_s:g} s",
            err=True,
        )
        raise SystemExit(1)
    click.echo(f"healthy: {service} alive on site {site}: {', '.join(found)}")
