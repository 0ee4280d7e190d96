"""Render the Zenoh router and client configurations of a tla-edge site from its credentials.

    python deploy/zenoh/render.py                    # rewrite the committed dev files
    python deploy/zenoh/render.py --check            # exit 1 if they differ from a rendering
    python deploy/zenoh/render.py --credentials creds.txt --tls --out DIR \\
        [--router-endpoint tls/tla-router:7447] [--tls-dir /etc/tla/tls]

The one input is the router's user/password dictionary (`transport/auth/usrpwd`, one
`user:password` a line). A user's role is its name up to the first `-`:

    activemap[-x]   the active map: subscribes ingest and vehicle gps/tyre, writes map/**
    advisory[-x]    the advisory service: reads map and vehicle gps/can, writes advisories
    hmi[-x]         the HMI: reads map, vehicles, advisories, liveliness and stats
    operator[-x]    reads like the HMI and puts dynamic speed limits (ingest/limit)
    controller[-x]  a traffic-light controller or SPaT gateway: puts ingest/spat/** only
    simulator[-x]   the demo simulator: controllers and every vehicle at once
    vehicle-<id>    one vehicle: puts only its own gps/can/tyre and liveliness token, gets and
                    subscribes the map, receives only its own advisories

Output (in `--out`, default this directory): `router.json5` (TCP listener, user/password
authentication, access control) or with `--tls` `router-tls.json5` (TLS listener with mutual
TLS, each ACL subject also bound to the certificate common name = the user name), and one
`client-<user>.json5` per user (with `--tls`: `client-<user>.tls.json5`), which services and
devices pass to `--zenoh-config`. Without `--out` the committed development files are rendered:
both router profiles, the TCP client files from `credentials.dev.txt`, and the Kubernetes
ConfigMap of the TLS router profile (`deploy/k8s/zenoh-router-config.yaml`).

Access control (zenohd 1.10 `access_control`): default deny; each rule allows message kinds on
key expressions in one flow direction (ingress = from that client into the router, egress =
from the router to it), and a message is allowed when an allowing rule's key expression
includes the message's. Every key expression starts with `tla/*/`: one credential works on every
site of the router. Every role may declare subscribers anywhere under `tla/**` and learn where
subscribers and queryables are (so a declared publisher or querier can route): what a role
may read is decided where data leaves the router (egress put, reply and liveliness token),
what it may write where data enters (ingress put, reply, token, query). Deletes are allowed to
nobody.
"""

import argparse
import difflib
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
DEV_CREDENTIALS = HERE / "credentials.dev.txt"
ROLES = ("activemap", "advisory", "hmi", "operator", "controller", "simulator", "vehicle")
ROUTER_PORT = 7447

Rule = dict[str, Any]


class RenderError(ValueError):
    """A credentials file that cannot be rendered (the message names the line)."""


@dataclass(frozen=True)
class User:
    """One line of the dictionary: a user name, its password and the role it implies."""

    name: str
    password: str
    role: str
    vehicle: str | None = None


def parse_credentials(text: str, source: str = "credentials") -> list[User]:
    """The users of a `user:password` dictionary (zenohd's format), with their roles."""
    users: list[User] = []
    seen: set[str] = set()
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        name, sep, password = line.partition(":")
        name, password = name.strip(), password.strip()
        where = f"{source}:{number}"
        if not sep or not name or not password:
            raise RenderError(f"{where}: expected user:password")
        if name in seen:
            raise RenderError(f"{where}: user {name!r} is given twice")
        if not all(c.isalnum() or c in "-_" for c in name):
            raise RenderError(f"{where}: user {name!r} may hold only letters, digits, - and _")
        seen.add(name)
        role, _, rest = name.partition("-")
        if role not in ROLES:
            raise RenderError(f"{where}: user {name!r}: unknown role {role!r} (one of {ROLES})")
        if role == "vehicle":
            if not rest:
                raise RenderError(f"{where}: a vehicle user is vehicle-<vehicle id>")
            users.append(User(name, password, role, vehicle=rest))
        else:
            users.append(User(name, password, role))
    if not users:
        raise RenderError(f"{source}: no users")
    return users


def _rule(rid: str, flow: str, messages: Sequence[str], key_exprs: Sequence[str]) -> Rule:
    return {
        "id": rid,
        "messages": list(messages),
        "flows": [flow],
        "permission": "allow",
        "key_exprs": list(key_exprs),
    }


MAP = "tla/*/map/**"
STATS = "tla/*/stats/**"
SPAT = "tla/*/ingest/spat/**"
LIMIT = "tla/*/ingest/limit/*"


def _vehicle_keys(vehicle: str, kinds: Iterable[str]) -> list[str]:
    return [f"tla/*/vehicle/{vehicle}/{kind}" for kind in kinds]


def _service_rules(role: str) -> list[Rule]:
    """A service's own liveliness token and stats queryable (and probing them for health)."""
    own_alive = f"tla/*/alive/{role}/*"
    own_stats = f"tla/*/stats/{role}/*"
    return [
        _rule(f"{role}-alive-in", "ingress", ["liveliness_token", "liveliness_query"], [own_alive]),
        _rule(f"{role}-alive-out", "egress", ["liveliness_token"], [own_alive]),
        _rule(f"{role}-stats-in", "ingress", ["declare_queryable", "reply"], [own_stats]),
        _rule(f"{role}-stats-out", "egress", ["query"], [STATS]),
    ]


def _observer_rules(prefix: str) -> list[Rule]:
    """Read the map, vehicle samples, advisories, liveliness and stats (HMI, operators)."""
    watched = [MAP, "tla/*/vehicle/*/gps", "tla/*/vehicle/*/can", "tla/*/vehicle/*/advisory"]
    return [
        _rule(f"{prefix}-watch-out", "egress", ["put"], watched),
        _rule(f"{prefix}-get-in", "ingress", ["query"], [MAP, STATS]),
        _rule(f"{prefix}-get-out", "egress", ["reply"], [MAP, STATS]),
        _rule(f"{prefix}-tokens-in", "ingress", ["liveliness_query"], ["tla/*/alive/**"]),
        _rule(f"{prefix}-tokens-out", "egress", ["liveliness_token"], ["tla/*/alive/**"]),
    ]


def _shared_rules(role: str) -> list[Rule]:
    """What every role may do: declare subscribers and learn where subscribers and queryables
    are. Reads are gated where data leaves the router (egress put, reply, liveliness token),
    not at the declaration, so a service may subscribe as widely as it likes (the advisory
    subscribes `vehicle/*/*`) and still receives only what its role may read."""
    return [
        _rule(
            f"{role}-subscribe-in",
            "ingress",
            ["declare_subscriber", "declare_liveliness_subscriber"],
            ["tla/**"],
        ),
        _rule(
            f"{role}-routes-out", "egress", ["declare_subscriber", "declare_queryable"], ["tla/**"]
        ),
    ]


def role_rules(role: str) -> list[Rule]:
    """The rules every user of `role` gets (vehicles: the part shared by all vehicles)."""
    shared = _shared_rules(role)
    if role == "activemap":
        ingest = [SPAT, LIMIT, "tla/*/vehicle/*/tyre", "tla/*/vehicle/*/gps"]
        return [
            *shared,
            _rule("activemap-ingest-out", "egress", ["put"], ingest),
            _rule("activemap-map-in", "ingress", ["put", "declare_queryable", "reply"], [MAP]),
            _rule("activemap-map-out", "egress", ["query"], [MAP]),
            *_service_rules(role),
        ]
    if role == "advisory":
        reads = [MAP, "tla/*/vehicle/*/gps", "tla/*/vehicle/*/can"]
        tokens = ["tla/*/alive/vehicle/*", "tla/*/alive/activemap/*"]
        return [
            *shared,
            _rule("advisory-read-out", "egress", ["put"], reads),
            _rule("advisory-map-in", "ingress", ["query"], [MAP]),
            _rule("advisory-map-out", "egress", ["reply"], [MAP]),
            _rule("advisory-tokens-in", "ingress", ["liveliness_query"], tokens),
            _rule("advisory-tokens-out", "egress", ["liveliness_token"], tokens),
            _rule("advisory-advice-in", "ingress", ["put"], ["tla/*/vehicle/*/advisory"]),
            *_service_rules(role),
        ]
    if role == "hmi":
        return [*shared, *_observer_rules("hmi"), *_service_rules(role)]
    if role == "operator":
        return [
            *shared,
            *_observer_rules("operator"),
            _rule("operator-limit-in", "ingress", ["put"], [LIMIT]),
        ]
    if role == "controller":
        return [*shared, _rule("controller-spat-in", "ingress", ["put"], [SPAT])]
    if role == "simulator":
        samples = ["tla/*/vehicle/*/gps", "tla/*/vehicle/*/can", "tla/*/vehicle/*/tyre"]
        return [
            *shared,
            _rule("simulator-put-in", "ingress", ["put"], [SPAT, *samples]),
            _rule(
                "simulator-vehicles-in", "ingress", ["liveliness_token"], ["tla/*/alive/vehicle/*"]
            ),
            _rule("simulator-watch-out", "egress", ["put"], ["tla/*/vehicle/*/advisory", MAP]),
            _rule("simulator-map-in", "ingress", ["query"], [MAP]),
            _rule("simulator-map-out", "egress", ["reply"], [MAP]),
            *_service_rules(role),
        ]
    if role == "vehicle":
        return [
            *shared,
            _rule("vehicle-map-in", "ingress", ["query"], [MAP]),
            _rule("vehicle-map-out", "egress", ["reply", "put"], [MAP]),
        ]
    raise RenderError(f"unknown role {role!r}")


def vehicle_rules(vehicle: str) -> list[Rule]:
    """What only vehicle `vehicle` may do: put its own samples and token, read its advice."""
    own = f"vehicle-{vehicle}"
    return [
        _rule(f"{own}-samples-in", "ingress", ["put"], _vehicle_keys(vehicle, ("gps", "can"))),
        _rule(f"{own}-tyre-in", "ingress", ["put"], _vehicle_keys(vehicle, ("tyre",))),
        _rule(
            f"{own}-alive-in", "ingress", ["liveliness_token"], [f"tla/*/alive/vehicle/{vehicle}"]
        ),
        _rule(f"{own}-advice-out", "egress", ["put"], _vehicle_keys(vehicle, ("advisory",))),
    ]


def access_control(users: Sequence[User], bind_cert_cn: bool) -> dict[str, Any]:
    """The `access_control` section for `users` (one ACL subject per user)."""
    subjects: list[dict[str, Any]] = []
    for user in users:
        subject: dict[str, Any] = {"id": f"user-{user.name}", "usernames": [user.name]}
        if bind_cert_cn:
            subject["cert_common_names"] = [user.name]
        subjects.append(subject)
    rules: list[Rule] = []
    policies: list[dict[str, Any]] = []
    for role in ROLES:
        members = [f"user-{u.name}" for u in users if u.role == role]
        if not members:
            continue
        shared = role_rules(role)
        rules.extend(shared)
        policies.append({"id": role, "rules": [r["id"] for r in shared], "subjects": members})
    for user in users:
        if user.vehicle is not None:
            own = vehicle_rules(user.vehicle)
            rules.extend(own)
            policies.append(
                {
                    "id": user.name,
                    "rules": [r["id"] for r in own],
                    "subjects": [f"user-{user.name}"],
                }
            )
    ids = [r["id"] for r in rules]
    if len(set(ids)) != len(ids):
        raise RenderError(f"duplicate rule ids: {sorted({i for i in ids if ids.count(i) > 1})}")
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def router_config(
    users: Sequence[User],
    *,
    tls: bool,
    dictionary_file: str = "/etc/zenoh/credentials.txt",
    tls_dir: str = "/etc/zenoh/tls",
) -> dict[str, Any]:
    """The zenohd configuration: listener, authentication, access control, no scouting."""
    transport: dict[str, Any] = {"auth": {"usrpwd": {"dictionary_file": dictionary_file}}}
    if tls:
        transport["link"] = {
            "tls": {
                "root_ca_certificate": f"{tls_dir}/ca.pem",
                "listen_certificate": f"{tls_dir}/router.pem",
                "listen_private_key": f"{tls_dir}/router.key",
                "enable_mtls": True,
                "close_link_on_expiration": True,
            }
        }
    proto = "tls" if tls else "tcp"
    return {
        "mode": "router",
        "listen": {"endpoints": [f"{proto}/[::]:{ROUTER_PORT}"]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": transport,
        "access_control": access_control(users, bind_cert_cn=tls),
    }


def client_config(
    user: User, *, endpoint: str, tls: bool, tls_dir: str = "/etc/tla/tls"
) -> dict[str, Any]:
    """A client's configuration: client mode, the router, its credentials, no scouting."""
    transport: dict[str, Any] = {"auth": {"usrpwd": {"user": user.name, "password": user.password}}}
    if tls:
        transport["link"] = {
            "tls": {
                "root_ca_certificate": f"{tls_dir}/ca.pem",
                "enable_mtls": True,
                "connect_certificate": f"{tls_dir}/{user.name}.pem",
                "connect_private_key": f"{tls_dir}/{user.name}.key",
            }
        }
    return {
        "mode": "client",
        "connect": {"endpoints": [endpoint]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": transport,
    }


def dump(config: dict[str, Any], header: str) -> str:
    """JSON5 text (plain JSON is valid JSON5) under a `//` comment header."""
    lines = [f"// {line}".rstrip() for line in header.strip().splitlines()]
    return "\n".join(lines) + "\n" + json.dumps(config, indent=2) + "\n"


ROUTER_HEADER = """\
zenohd {version} configuration of a tla-edge site ({profile}).
GENERATED by deploy/zenoh/render.py from {source}: edit that, re-render, never edit this.
Users and roles: docs/deploy.md "Credentials and access control".
"""
CLIENT_HEADER = """\
Zenoh client configuration of user '{user}' (role {role}) for tla-edge services and devices.
GENERATED by deploy/zenoh/render.py from {source}. Use: tla <service> --zenoh-config THIS
{warning}"""
DEV_WARNING = "DEVELOPMENT CREDENTIALS: never use them on a real site (docs/deploy.md)."


def render(
    users: Sequence[User],
    *,
    source: str,
    tls: bool,
    routers: Sequence[bool],
    endpoint: str | None = None,
    tls_dir: str = "/etc/tla/tls",
    dev: bool = False,
) -> dict[str, str]:
    """File name -> text of every file to write."""
    files: dict[str, str] = {}
    for router_tls in routers:
        name = "router-tls.json5" if router_tls else "router.json5"
        profile = "production: TLS with client certificates" if router_tls else "edge/dev: TCP"
        header = ROUTER_HEADER.format(version="1.10.2", profile=profile, source=source)
        files[name] = dump(router_config(users, tls=router_tls), header)
    proto = "tls" if tls else "tcp"
    ep = endpoint or f"{proto}/router:{ROUTER_PORT}"
    for user in users:
        name = f"client-{user.name}.tls.json5" if tls else f"client-{user.name}.json5"
        header = CLIENT_HEADER.format(
            user=user.name, role=user.role, source=source, warning=DEV_WARNING if dev else ""
        )
        files[name] = dump(client_config(user, endpoint=ep, tls=tls, tls_dir=tls_dir), header)
    return files


K8S_CONFIGMAP = "../k8s/zenoh-router-config.yaml"


def k8s_configmap(router_json5: str) -> str:
    """The Kubernetes ConfigMap `tla-zenoh-router` holding `router_json5` as `router.json5`."""
    body = "".join(f"    {line}\n" if line else "\n" for line in router_json5.splitlines())
    return (
        "# GENERATED by deploy/zenoh/render.py from deploy/zenoh/router-tls.json5: never edit.\n"
        "apiVersion: v1\n"
        "kind: ConfigMap\n"
        "metadata:\n"
        "  name: tla-zenoh-router\n"
        "  labels:\n"
        "    app.kubernetes.io/part-of: tla-edge\n"
        "    app.kubernetes.io/component: router\n"
        "data:\n"
        "  router.json5: |\n" + body
    )


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--credentials", type=Path, default=None, help="user:password file")
    parser.add_argument("--out", type=Path, default=None, help="output directory")
    parser.add_argument("--tls", action="store_true", help="TLS client files (and router)")
    parser.add_argument("--router-endpoint", default=None, help="endpoint in client files")
    parser.add_argument("--tls-dir", default="/etc/tla/tls", help="certificates of clients")
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    args = parser.parse_args(argv)
    credentials = args.credentials or DEV_CREDENTIALS
    dev = args.credentials is None and args.out is None
    try:
        users = parse_credentials(credentials.read_text(encoding="utf-8"), str(credentials))
    except (OSError, RenderError) as exc:
        sys.stderr.write(f"render: {exc}\n")
        return 2
    source = credentials.name if dev else str(credentials)
    files = render(
        users,
        source=source,
        tls=args.tls,
        routers=(False, True) if dev else (args.tls,),
        endpoint=args.router_endpoint,
        tls_dir=args.tls_dir,
        dev=dev,
    )
    if dev:
        files[K8S_CONFIGMAP] = k8s_configmap(files["router-tls.json5"])
    out: Path = args.out or HERE
    stale = []
    for name, text in files.items():
        path = (out / name).resolve()
        old = path.read_text(encoding="utf-8") if path.exists() else ""
        if old == text:
            continue
        if args.check:
            stale.append(name)
            diff = difflib.unified_diff(
                old.splitlines(), text.splitlines(), str(path), "rendered", lineterm="", n=1
            )
            sys.stderr.write("\n".join(diff) + "\n")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
    if stale:
        sys.stderr.write(f"render: out of date: {', '.join(stale)}\n")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
