"""`tla status`: what is alive on a site, and each service's counters.

    tla status [--site demo] [--json] [--timeout 2.0]
               [--connect EP] [--listen EP] [--zenoh-config FILE] [--mode M] [--multicast]

One liveliness `get` on `tla/{site}/alive/**` lists the service instances
(`alive/{service}/{instance}`) and the connected vehicles (`alive/vehicle/{id}`); one `get` on
`tla/{site}/stats/**` collects every instance's `ServiceStats`. Printed grouped by service (or
as one JSON object with `--json`).

Choices: with no `--connect`, `--listen` or `--zenoh-config` (nor `TLA_*` variables) it
connects to `tcp/127.0.0.1:7447`, where `tla demo` listens by default. Its Zenoh mode is
`client` unless told otherwise: a client hands its queries to the router or peer it connects
to, which knows every token and queryable, whereas a peer that has just opened may not have
learnt of them yet and would report too little. Exit code 0 when at least
one token is alive, 1 when nothing is (so it serves as a health check), 2 on bad arguments.
A stats reply that does not decode is listed under `errors`, never fatal.
"""

import json
from dataclasses import dataclass, field
from typing import Any

import click
import zenoh

from services.common.cli_options import open_session, site_option
from services.common.zenoh_setup import ZenohSettings, zenoh_options
from services.contract import DecodeError, ServiceStats, decode, keys
from services.contract.ids import InvalidIdError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where `tla status` connects when told nothing else (the `tla demo` default)."""
DEFAULT_TIMEOUT_S = 2.0


@dataclass
class Instance:
    """One service instance: alive (its token seen) and its counters, if it answered."""

    alive: bool = False
    stats: ServiceStats | None = None


@dataclass
class SiteStatus:
    """What a site has alive, by service and instance, and its vehicles."""

    site: str
    services: dict[str, dict[str, Instance]] = field(default_factory=dict)
    vehicles: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def instance(self, service: str, instance: str) -> Instance:
        """The entry of `service`/`instance`, created if new."""
        return self.services.setdefault(service, {}).setdefault(instance, Instance())

    @property
    def anything_alive(self) -> bool:
        """Whether any token (service or vehicle) was seen."""
        return bool(self.vehicles) or any(
            i.alive for by_instance in self.services.values() for i in by_instance.values()
        )

    def to_json(self) -> dict[str, Any]:
        """The status as plain JSON data."""
        return {
            "site": self.site,
            "services": {
                service: {
                    name: {
                        "alive": inst.alive,
                        "stats": None if inst.stats is None else inst.stats.model_dump(),
                    }
                    for name, inst in sorted(by_instance.items())
                }
                for service, by_instance in sorted(self.services.items())
            },
            "vehicles": self.vehicles,
            "errors": self.errors,
        }


def collect_status(session: zenoh.Session, site: str, timeout_s: float) -> SiteStatus:
    """Ask the site's liveliness tokens and stats queryables (two gets, `timeout_s` each)."""
    status = SiteStatus(site)
    vehicles: set[str] = set()
    for reply in session.liveliness().get(keys.alive_all(site), timeout=timeout_s):
        if reply.ok is None:
            continue
        key = str(reply.ok.key_expr)
        pattern = keys.pattern_of(key)
        if pattern is keys.ALIVE_VEHICLE:
            vehicles.add(keys.ALIVE_VEHICLE.parse(key)["vehicle"])
        elif pattern is keys.ALIVE_SERVICE:
            ids = keys.ALIVE_SERVICE.parse(key)
            status.instance(ids["service"], ids["instance"]).alive = True
        else:
            status.errors.append(f"{key}: not a liveliness key of the key space")
    status.vehicles = sorted(vehicles)
    for reply in session.get(keys.stats_all(site), timeout=timeout_s):
        if reply.ok is None:
            error = reply.err.payload.to_string() if reply.err is not None else "?"
            status.errors.append(f"a stats query failed: {error}")
            continue
        sample = reply.ok
        key = str(sample.key_expr)
        try:
            ids = keys.STATS.parse(key)
            stats = decode(ServiceStats, sample.payload.to_bytes(), str(sample.encoding))
        except (InvalidIdError, DecodeError) as exc:
            status.errors.append(f"{key}: {exc}")
            continue
        status.instance(ids["service"], ids["instance"]).stats = stats
    return status


def _counts(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"


def format_status(status: SiteStatus) -> str:
    """The status as text, one block per service."""
    n_instances = sum(len(by_instance) for by_instance in status.services.values())
    lines = [
        f"site {status.site}: {n_instances} service instance(s), "
        f"{len(status.vehicles)} vehicle(s) alive"
    ]
    for service, by_instance in sorted(status.services.items()):
        lines.append(f"{service}:")
        for name, inst in sorted(by_instance.items()):
            state = "alive" if inst.alive else "no token"
            lines.append(f"  {name} ({state})")
            if inst.stats is None:
                lines.append("    no stats reply")
                continue
            lines.append(f"    accepted: {_counts(inst.stats.accepted)}")
            rejected = {
                f"{pattern} {reason}": n
                for pattern, by_reason in inst.stats.rejected.items()
                for reason, n in by_reason.items()
            }
            lines.append(f"    rejected: {_counts(rejected)}")
    if status.vehicles:
        lines.append(f"vehicles: {', '.join(status.vehicles)}")
    lines.extend(f"error: {e}" for e in status.errors)
    if not status.anything_alive:
        lines.append(f"nothing alive on site {status.site}")
    return "\n".join(lines)


def status_settings(settings: ZenohSettings) -> ZenohSettings:
    """`settings` with this command's defaults: connect to `DEFAULT_ENDPOINT` when nothing says
    where to go, and Zenoh mode `client` unless a flag, variable or the config file sets one."""
    update: dict[str, object] = {}
    if settings.zenoh_config is None:
        if not settings.connect and not settings.listen:
            update["connect"] = [DEFAULT_ENDPOINT]
        if "mode" not in settings.model_fields_set:
            update["mode"] = "client"
    return settings.model_copy(update=update) if update else settings


@click.command()
@site_option()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option(
    "--timeout",
    "timeout_s",
    type=click.FloatRange(min=0.0, min_open=True),
    default=DEFAULT_TIMEOUT_S,
    show_default=True,
    help="How long to wait for the replies of each get, s.",
)
@zenoh_options
def status(*, site: str, as_json: bool, timeout_s: float, zenoh_settings: ZenohSettings) -> None:
    """List the services and vehicles alive on a site, with each service's counters.

    Connects to tcp/127.0.0.1:7447 (tla demo's default) unless told otherwise.
    Exit code 1 when nothing is alive.
    """
    try:
        keys.alive_all(site)
    except InvalidIdError as exc:
        raise click.BadParameter(str(exc), param_hint="'--site'") from exc
    settings = status_settings(zenoh_settings)
    session = open_session(settings)
    with session:
        result = collect_status(session, site, timeout_s)
    if as_json:
        click.echo(json.dumps(result.to_json()))
    else:
        click.echo(format_status(result))
    if not result.anything_alive:
        click.get_current_context().exit(1)
