"""Reaching a tla-edge deployment from outside: its endpoint, site and credentials, one Zenoh
client session per role, and — when no endpoint is given — a deployment of our own.

Our own deployment is what `deploy/compose.yaml` runs, as local processes: a real `zenohd`
1.10.2 with `deploy/zenoh/router.json5` (user/password authentication and access control),
and `tla activemap` and `tla advisory` subprocesses using `deploy/zenoh/client-*.json5`. When
no `zenohd` binary is found, a Zenoh router-mode session in a Python process stands in for it,
without authentication or access control (`Target.label` says which; ACL tests skip).
"""

import json
import os
import queue
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh

REPO = Path(__file__).resolve().parents[2]
ZENOH_DIR = REPO / "deploy" / "zenoh"
ROUTER_CONFIG = ZENOH_DIR / "router.json5"
DEV_CREDENTIALS = ZENOH_DIR / "credentials.dev.txt"
SCENARIO = REPO / "scenarios" / "paper-corridor-4tl.json"
TLA = Path(sys.executable).parent / "tla"
ZENOHD_VERSION = "1.10.2"
INSTANCE = "contract"
TIMEOUT_S = 10.0


def free_port() -> int:
    """A TCP port free on loopback right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(check: Callable[[], bool], timeout_s: float = TIMEOUT_S, what: str = "") -> None:
    """Poll `check` until it is true; AssertionError naming `what` after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            raise AssertionError(f"not in time ({timeout_s:g} s): {what or check}")
        time.sleep(0.02)


def find_zenohd() -> tuple[Path | None, str]:
    """The zenohd binary to use (`TLA_ZENOHD`, PATH, ~/.cargo/bin) and why not if None."""
    if os.environ.get("TLA_ZENOHD") == "none":
        return None, "TLA_ZENOHD=none"
    candidates = [os.environ.get("TLA_ZENOHD"), shutil.which("zenohd")]
    candidates.append(str(Path.home() / ".cargo" / "bin" / "zenohd"))
    for candidate in candidates:
        if not candidate or not Path(candidate).is_file():
            continue
        out = subprocess.run(
            [candidate, "--version"], capture_output=True, text=True, timeout=30, check=False
        )
        if f"zenohd v{ZENOHD_VERSION}" in out.stdout + out.stderr:
            return Path(candidate), ""
        return None, f"{candidate} is not zenohd {ZENOHD_VERSION}: {out.stdout.strip()[:80]}"
    return None, (
        f"no zenohd binary (TLA_ZENOHD, PATH, ~/.cargo/bin); build it with "
        f"`cargo install zenohd --locked --version {ZENOHD_VERSION}`"
    )


def read_credentials(path: Path) -> dict[str, str]:
    """user -> password from a zenohd `user:password` dictionary file."""
    users: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            user, _, password = line.strip().partition(":")
            users[user.strip()] = password.strip()
    return users


@dataclass
class Target:
    """A deployment under test and how to join it as each role."""

    endpoint: str
    site: str
    label: str
    credentials: dict[str, str] | None = None
    """user -> password; None: an open deployment (no authentication)."""
    acl: bool = False
    """Whether the router enforces the repository's access control."""
    vehicle: str = "contract-a"
    other_vehicle: str = "contract-b"
    tls_ca: Path | None = None
    tls_cert_dir: Path | None = None

    def user(self, role: str) -> str | None:
        """The user name the tests use for `role` (controller, operator, vehicle, other)."""
        if self.credentials is None:
            return None
        if role == "vehicle":
            wanted = f"vehicle-{self.vehicle}"
        elif role == "other":
            wanted = f"vehicle-{self.other_vehicle}"
        else:
            names = [u for u in self.credentials if u == role or u.startswith(f"{role}-")]
            wanted = names[0] if names else role
        if wanted not in self.credentials:
            raise AssertionError(f"the credentials hold no user {wanted!r} (role {role})")
        return wanted

    def config(self, user: str | None, password: str | None = None) -> zenoh.Config:
        """A client configuration for `user` (its password from the credentials)."""
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("client"))
        conf.insert_json5("connect/endpoints", json.dumps([self.endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if user is not None:
            secret = password if password is not None else (self.credentials or {}).get(user)
            conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(secret))
        if self.tls_ca is not None:
            conf.insert_json5(
                "transport/link/tls/root_ca_certificate", json.dumps(str(self.tls_ca))
            )
            if self.tls_cert_dir is not None and user is not None:
                for item, suffix in (("certificate", "pem"), ("private_key", "key")):
                    path = str(self.tls_cert_dir / f"{user}.{suffix}")
                    conf.insert_json5(f"transport/link/tls/connect_{item}", json.dumps(path))
                conf.insert_json5("transport/link/tls/enable_mtls", "true")
        return conf

    def open(self, role: str) -> zenoh.Session:
        """A client session as `role`."""
        return zenoh.open(self.config(self.user(role)))

    def key(self, template: str, **ids: str) -> str:
        """`template` (e.g. `tla/{site}/map/**`) filled with this site and `ids`."""
        return template.format(site=self.site, **ids)


@dataclass
class Received:
    """One sample as it arrived."""

    key: str
    payload: bytes
    encoding: str
    kind: zenoh.SampleKind

    def json(self) -> Any:
        return json.loads(self.payload)


class Watch:
    """A subscriber that keeps every sample, to wait for some and to prove others never came."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.key_expr = key_expr
        self.samples: queue.Queue[Received] = queue.Queue()
        self.seen: list[Received] = []
        self._sub = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.samples.put(
            Received(
                str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding), sample.kind
            )
        )

    def _pull(self, timeout_s: float) -> Received | None:
        try:
            item = self.samples.get(timeout=max(timeout_s, 0.0))
        except queue.Empty:
            return None
        self.seen.append(item)
        return item

    def next(
        self, check: Callable[[Received], bool], timeout_s: float = TIMEOUT_S, what: str = ""
    ) -> Received:
        """The next sample passing `check` (others are kept in `seen`)."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            item = self._pull(left)
            if item is not None and check(item):
                return item
        raise AssertionError(f"nothing on {self.key_expr} in {timeout_s:g} s: {what}")

    def drain(self, quiet_s: float = 0.3) -> list[Received]:
        """Everything arriving until nothing has come for `quiet_s`."""
        got: list[Received] = []
        while (item := self._pull(quiet_s)) is not None:
            got.append(item)
        return got

    def close(self) -> None:
        self._sub.undeclare()


def wait_matching(session: zenoh.Session, key: str, timeout_s: float = 30.0) -> None:
    """Until the router knows a subscriber for `key` (a publisher's matching status)."""
    publisher = session.declare_publisher(key)
    try:
        wait_until(lambda: publisher.matching_status.matching, timeout_s, f"subscriber of {key}")
    finally:
        publisher.undeclare()


def alive(session: zenoh.Session, site: str, service: str) -> list[str]:
    """Liveliness tokens of `service` on `site`."""
    replies = session.liveliness().get(f"tla/{site}/alive/{service}/*", timeout=2.0)
    return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)


class Process:
    """A subprocess whose output goes to a log file; stopped by SIGINT, then killed."""

    def __init__(self, name: str, args: list[str], log_dir: Path, env: dict[str, str]) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self._log: IO[str] = self.log_path.open("w", encoding="utf-8")
        self.proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT, env=env
        )

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def log(self, tail: int = 40) -> str:
        lines = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        return "\n".join(re.sub(r"\x1b\[[0-9;]*m", "", ln) for ln in lines[-tail:])

    def stop(self, timeout_s: float = 15.0) -> int:
        if self.running:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait(5.0)
        self._log.close()
        return code


def service_env(data_dir: Path) -> dict[str, str]:
    """The environment of our service processes: no inherited TLA_* settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("TLA_")}
    env["XDG_DATA_HOME"] = str(data_dir)
    env["TLA_LOG_LEVEL"] = "INFO"
    return env


def wait_port(port: int, proc: Process, timeout_s: float = 20.0) -> None:
    """Until something accepts TCP connections on 127.0.0.1:`port` (or `proc` dies)."""

    def accepting() -> bool:
        if not proc.running:
            raise AssertionError(f"{proc.name} exited:\n{proc.log()}")
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0

    wait_until(accepting, timeout_s, f"{proc.name} listening on {port}")


@dataclass
class OwnDeployment:
    """A router and the services, as processes, for the contract tests' own use."""

    target: Target
    processes: list[Process] = field(default_factory=list)

    def stop(self) -> dict[str, int]:
        return {p.name: p.stop() for p in reversed(self.processes)}


def start_router(zenohd: Path | None, port: int, log_dir: Path, env: dict[str, str]) -> Process:
    """zenohd with the repository's configuration on `port`, or the Python stand-in."""
    listen = json.dumps([f"tcp/127.0.0.1:{port}"])
    if zenohd is not None:
        args = [
            str(zenohd),
            "-c",
            str(ROUTER_CONFIG),
            "--cfg",
            f"transport/auth/usrpwd/dictionary_file:{json.dumps(str(DEV_CREDENTIALS))}",
            "--cfg",
            f"listen/endpoints:{listen}",
        ]
        router = Process("zenohd", args, log_dir, {**env, "RUST_LOG": "info"})
    else:
        script = Path(__file__).with_name("python_router.py")
        router = Process("python-router", [sys.executable, str(script), listen], log_dir, env)
    wait_port(port, router)
    return router


def start_own(
    site: str, zenohd: Path | None, work: Path, vehicle: str, other: str
) -> OwnDeployment:
    """Router, `tla activemap` and `tla advisory`, ready (tokens up, subscribers routed)."""
    port = free_port()
    env = service_env(work / "data")
    router = start_router(zenohd, port, work, env)
    endpoint = f"tcp/127.0.0.1:{port}"
    if zenohd is not None:
        label = f"own: zenohd {ZENOHD_VERSION} with deploy/zenoh/router.json5 (ACL on)"
        target = Target(endpoint, site, label, read_credentials(DEV_CREDENTIALS), True)
    else:
        target = Target(endpoint, site, "own: Python router-mode session (no auth, no ACL)")
    target.vehicle, target.other_vehicle = vehicle, other
    own = OwnDeployment(target, [router])

    def zenoh_args(user: str) -> list[str]:
        common = ["--connect", endpoint, "--zenoh-mode", "client", "--no-multicast"]
        if zenohd is None:
            return common
        return ["--zenoh-config", str(ZENOH_DIR / f"client-{user}.json5"), *common]

    try:
        own.processes.append(
            Process(
                "activemap",
                [
                    *(str(TLA), "activemap", "--map", str(SCENARIO), "--db", str(work / "map.db")),
                    *("--site", site, "--instance", INSTANCE, *zenoh_args("activemap")),
                ],
                work,
                env,
            )
        )
        own.processes.append(
            Process(
                "advisory",
                [
                    *(str(TLA), "advisory", "--site", site, "--instance", INSTANCE),
                    *zenoh_args("advisory"),
                ],
                work,
                env,
            )
        )
        with target.open("operator") as probe:
            for service in ("activemap", "advisory"):
                proc = next(p for p in own.processes if p.name == service)

                def up(service: str = service, proc: Process = proc) -> bool:
                    if not proc.running:
                        raise AssertionError(f"{service} exited:\n{proc.log()}")
                    return bool(alive(probe, site, service))

                wait_until(up, 60.0, f"{service} liveliness token")
        with target.open("vehicle") as car:
            for topic in ("gps", "can"):
                wait_matching(car, f"tla/{site}/vehicle/{vehicle}/{topic}")
    except BaseException:
        own.stop()
        raise
    return own


def sessions(target: Target, roles: list[str]) -> Iterator[dict[str, zenoh.Session]]:
    """One open session per role, closed afterwards."""
    opened: dict[str, zenoh.Session] = {}
    try:
        for role in roles:
            opened[role] = target.open(role)
        yield opened
    finally:
        for s in opened.values():
            s.close()
