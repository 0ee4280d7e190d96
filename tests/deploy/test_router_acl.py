"""The access control of deploy/zenoh/router.json5 (and router-tls.json5) proven on a real
zenohd 1.10.2: for each role, what it may do works and what it may not is dropped.

No services run here: the router alone, and one session per user of the dev credentials.
Each denial is checked next to a positive control on the same subscriber (see `Probe`), so a
router that let the message through fails the test. Skipped, saying why, without zenohd.
"""

import json
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from ..contract.live import (
    DEV_CREDENTIALS,
    ZENOH_DIR,
    Process,
    Target,
    Watch,
    find_zenohd,
    free_port,
    read_credentials,
    service_env,
    start_router,
    wait_matching,
    wait_port,
)

pytestmark = pytest.mark.zenoh
ZENOHD, WHY = find_zenohd()
needs_zenohd = pytest.mark.skipif(
    ZENOHD is None, reason=f"needs zenohd 1.10.2 to prove the router's access control: {WHY}"
)
MARGIN_S = 0.3
SITE = "acl"


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Target]:
    work = tmp_path_factory.mktemp("acl")
    port = free_port()
    proc = start_router(ZENOHD, port, work, service_env(work))
    target = Target(
        f"tcp/127.0.0.1:{port}", SITE, "zenohd", read_credentials(DEV_CREDENTIALS), True
    )
    try:
        yield target
    finally:
        proc.stop()


class Probe:
    """Sessions of two users: `sender` sends, `receiver` listens; `delivered(...)` says
    whether the sender's message reached the receiver, after a control that must arrive."""

    def __init__(self, target: Target, sender: str, receiver: str) -> None:
        self.sender = zenoh.open(target.config(sender))
        self.receiver = zenoh.open(target.config(receiver))

    def delivered(self, listen: str, key: str, control: tuple[zenoh.Session, str]) -> bool:
        watch = Watch(self.receiver, listen)
        try:
            time.sleep(0.2)  # the subscription reaches the router
            self.sender.put(key, b"probe")
            time.sleep(0.1)
            control[0].put(control[1], b"control")
            watch.next(lambda r: r.payload == b"control", what=f"control on {control[1]}")
            watch.drain(MARGIN_S)
        finally:
            watch.close()
        return any(r.payload == b"probe" for r in watch.seen)

    def close(self) -> None:
        self.sender.close()
        self.receiver.close()


# (sender, key, receiver that may read it, allowed?)
PUTS = [
    ("controller", "tla/acl/ingest/spat/TL1", "activemap", True),
    ("vehicle-ego", "tla/acl/ingest/spat/TL1", "activemap", False),
    ("hmi", "tla/acl/ingest/spat/TL1", "activemap", False),
    ("operator", "tla/acl/ingest/limit/corridor", "activemap", True),
    ("controller", "tla/acl/ingest/limit/corridor", "activemap", False),
    ("vehicle-ego", "tla/acl/vehicle/ego/gps", "advisory", True),
    ("vehicle-ego", "tla/acl/vehicle/contract-a/gps", "advisory", False),
    ("vehicle-ego", "tla/acl/vehicle/ego/can", "advisory", True),
    ("vehicle-ego", "tla/acl/vehicle/contract-a/can", "advisory", False),
    ("vehicle-ego", "tla/acl/vehicle/ego/tyre", "activemap", True),
    ("vehicle-ego", "tla/acl/vehicle/contract-a/tyre", "activemap", False),
    ("activemap", "tla/acl/map/signal/TL1", "vehicle-ego", True),
    ("controller", "tla/acl/map/signal/TL1", "vehicle-ego", False),
    ("advisory", "tla/acl/map/signal/TL1", "vehicle-ego", False),
    ("vehicle-ego", "tla/acl/map/road/corridor", "hmi", False),
    ("advisory", "tla/acl/vehicle/ego/advisory", "vehicle-ego", True),
    ("vehicle-contract-a", "tla/acl/vehicle/ego/advisory", "vehicle-ego", False),
    ("activemap", "tla/acl/vehicle/ego/advisory", "hmi", False),
    ("simulator", "tla/acl/vehicle/ego/gps", "advisory", True),
    ("simulator", "tla/acl/ingest/spat/TL1", "activemap", True),
    ("simulator", "tla/acl/map/signal/TL1", "hmi", False),
]
# a user allowed to put on the receiver's subscription: the control
CONTROL = {
    "activemap": ("controller", "tla/acl/ingest/spat/TL1"),
    "advisory": ("vehicle-ego", "tla/acl/vehicle/ego/gps"),
    "vehicle-ego": ("advisory", "tla/acl/vehicle/ego/advisory"),
    "hmi": ("vehicle-ego", "tla/acl/vehicle/ego/gps"),
}


def listen_for(receiver: str, key: str) -> str:
    """The subscription `receiver` is allowed to declare that covers `key`."""
    topic = key.split("/")
    if receiver == "activemap":
        return (
            f"tla/acl/ingest/{topic[3]}/*"
            if topic[2] == "ingest"
            else f"tla/acl/vehicle/*/{topic[-1]}"
        )
    if receiver == "advisory":
        return f"tla/acl/vehicle/*/{topic[-1]}"
    if receiver == "vehicle-ego":
        return "tla/acl/map/**" if topic[2] == "map" else "tla/acl/vehicle/ego/advisory"
    return {"map": "tla/acl/map/**"}.get(topic[2], f"tla/acl/vehicle/*/{topic[-1]}")


def control_for(receiver: str, listen: str, target: Target) -> tuple[str, str]:
    if listen.startswith("tla/acl/map/"):
        return "activemap", "tla/acl/map/signal/TL9"
    if listen.endswith("/tyre"):
        return "vehicle-ego", "tla/acl/vehicle/ego/tyre"
    if listen.endswith("/can"):
        return "vehicle-ego", "tla/acl/vehicle/ego/can"
    if listen == "tla/acl/ingest/limit/*":
        return "operator", "tla/acl/ingest/limit/corridor"
    if listen.endswith("/advisory"):
        return "advisory", listen.replace("*", "ego")
    return CONTROL[receiver]


@needs_zenohd
@pytest.mark.parametrize(
    ("sender", "key", "receiver", "allowed"),
    PUTS,
    ids=[f"{s}-{'may' if a else 'not'}-put-{k.split('/', 2)[2]}" for s, k, _, a in PUTS],
)
def test_put_is_allowed_only_to_its_writers(
    router: Target, sender: str, key: str, receiver: str, allowed: bool
) -> None:
    listen = listen_for(receiver, key)
    control_user, control_key = control_for(receiver, listen, router)
    probe = Probe(router, sender, receiver)
    control = zenoh.open(router.config(control_user))
    try:
        assert probe.delivered(listen, key, (control, control_key)) is allowed
    finally:
        control.close()
        probe.close()


@needs_zenohd
def test_a_vehicle_cannot_subscribe_to_other_vehicles_advisories(router: Target) -> None:
    spy = zenoh.open(router.config("vehicle-contract-a"))
    owner = zenoh.open(router.config("vehicle-ego"))
    advisory = zenoh.open(router.config("advisory"))
    watches = [
        Watch(spy, "tla/acl/vehicle/ego/advisory"),
        Watch(spy, "tla/acl/vehicle/*/advisory"),
        Watch(spy, "tla/**"),
    ]
    own = Watch(owner, "tla/acl/vehicle/ego/advisory")
    try:
        wait_matching(advisory, "tla/acl/vehicle/ego/advisory")
        time.sleep(0.2)
        advisory.put("tla/acl/vehicle/ego/advisory", b"advice")
        own.next(lambda r: r.payload == b"advice", what="the owner's advice")
        time.sleep(MARGIN_S)
        assert [w.drain(0.05) for w in watches] == [[], [], []]
    finally:
        for w in [*watches, own]:
            w.close()
        for s in (spy, owner, advisory):
            s.close()


@needs_zenohd
def test_map_queries_are_answered_to_vehicles_but_stats_only_to_operators(
    router: Target,
) -> None:
    activemap = zenoh.open(router.config("activemap"))

    def answer(query: zenoh.Query) -> None:
        with query:
            for key in ("tla/acl/map/road/corridor", "tla/acl/stats/activemap/a"):
                if zenoh.KeyExpr(key).intersects(query.key_expr):
                    query.reply(key, b"{}")

    queryables = [
        activemap.declare_queryable("tla/acl/map/**", answer),
        activemap.declare_queryable("tla/acl/stats/activemap/a", answer),
    ]
    try:
        time.sleep(0.3)
        asked = {}
        for user in ("vehicle-ego", "operator", "hmi", "controller"):
            with zenoh.open(router.config(user)) as s:
                asked[user] = sorted(
                    str(r.ok.key_expr)
                    for sel in ("tla/acl/map/**", "tla/acl/stats/**")
                    for r in s.get(sel, timeout=2.0)
                    if r.ok is not None
                )
    finally:
        for q in queryables:
            q.undeclare()
        activemap.close()
    both = ["tla/acl/map/road/corridor", "tla/acl/stats/activemap/a"]
    assert asked == {
        "vehicle-ego": ["tla/acl/map/road/corridor"],
        "operator": both,
        "hmi": both,
        "controller": [],
    }


@needs_zenohd
def test_vehicle_liveliness_tokens_only_under_their_own_id(router: Target) -> None:
    ego = zenoh.open(router.config("vehicle-ego"))
    tokens = [
        ego.liveliness().declare_token("tla/acl/alive/vehicle/ego"),
        ego.liveliness().declare_token("tla/acl/alive/vehicle/contract-a"),
        ego.liveliness().declare_token("tla/acl/alive/advisory/fake"),
    ]
    try:
        time.sleep(0.3)
        with zenoh.open(router.config("operator")) as op:
            seen = sorted(
                str(r.ok.key_expr)
                for r in op.liveliness().get("tla/acl/alive/**", timeout=2.0)
                if r.ok is not None
            )
    finally:
        for t in tokens:
            t.undeclare()
        ego.close()
    assert seen == ["tla/acl/alive/vehicle/ego"]


@needs_zenohd
@pytest.mark.parametrize(
    ("user", "password"),
    [("vehicle-ego", "wrong"), ("nobody", "x"), (None, None)],
    ids=["wrong-password", "unknown-user", "no-credentials"],
)
def test_connections_without_valid_credentials_are_refused(
    router: Target, user: str | None, password: str | None
) -> None:
    with pytest.raises(zenoh.ZError):
        zenoh.open(router.config(user, password)).close()


@needs_zenohd
def test_tls_profile_needs_a_client_certificate_of_the_same_user(tmp_path: Path) -> None:
    certs = tmp_path / "certs"
    subprocess.run(
        ["sh", str(ZENOH_DIR / "make-certs.sh"), str(certs), str(DEV_CREDENTIALS)],
        check=True,
        capture_output=True,
    )
    port = free_port()
    cfg = {
        "transport/auth/usrpwd/dictionary_file": str(DEV_CREDENTIALS),
        "listen/endpoints": [f"tls/127.0.0.1:{port}"],
        "transport/link/tls/root_ca_certificate": str(certs / "ca.pem"),
        "transport/link/tls/listen_certificate": str(certs / "router.pem"),
        "transport/link/tls/listen_private_key": str(certs / "router.key"),
    }
    args = [str(ZENOHD), "-c", str(ZENOH_DIR / "router-tls.json5")]
    for key, value in cfg.items():
        args += ["--cfg", f"{key}:{json.dumps(value)}"]
    proc = Process("zenohd-tls", args, tmp_path, service_env(tmp_path))
    creds = read_credentials(DEV_CREDENTIALS)
    tls = Target(f"tls/localhost:{port}", SITE, "tls", creds, True, tls_ca=certs / "ca.pem")
    try:
        wait_port(port, proc)
        with pytest.raises(zenoh.ZError):  # no client certificate
            zenoh.open(tls.config("vehicle-ego")).close()
        tls.tls_cert_dir = certs
        advisory = zenoh.open(tls.config("advisory"))
        watch = Watch(advisory, "tla/acl/vehicle/*/gps")
        ego = zenoh.open(tls.config("vehicle-ego"))
        mixed_conf = tls.config("vehicle-ego")  # ego's password, contract-a's certificate
        for item, suffix in (("certificate", "pem"), ("private_key", "key")):
            path = json.dumps(str(certs / f"vehicle-contract-a.{suffix}"))
            mixed_conf.insert_json5(f"transport/link/tls/connect_{item}", path)
        mixed = zenoh.open(mixed_conf)
        try:
            time.sleep(0.3)
            mixed.put("tla/acl/vehicle/ego/gps", b"mixed")
            ego.put("tla/acl/vehicle/contract-a/gps", b"other")
            time.sleep(0.1)
            ego.put("tla/acl/vehicle/ego/gps", b"own")
            watch.next(lambda r: r.payload == b"own", what="ego's own fix over TLS")
            watch.drain(MARGIN_S)
            assert [r.payload for r in watch.seen] == [b"own"]
        finally:
            watch.close()
            for s in (mixed, ego, advisory):
                s.close()
    finally:
        proc.stop()
