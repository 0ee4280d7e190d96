"""`tla bench e2e`: GPS-put -> advisory-received latency through the real services, each in its
own process, and the largest fleet served.

Processes, all on loopback: a Zenoh router (`zenohd` if one is on PATH or in ~/.cargo/bin,
else a router-mode Zenoh session in a small Python process: the output says which), the active
map (`tla activemap`, paper road, SQLite in memory), one or more advisory replicas
(`tla advisory --shard k/S --workers W`), and per level one or more load generators
(`services.advisory.bench_loadgen`: N vehicles publishing CAN + GPS at 10 Hz). Every service
and generator is a Zenoh client of the router. This process only orchestrates, feeds the
signals' SPaT every 0.5 s (wall-clock time, fixed-time plans of the paper road) and reads
the advisories' counters (`get tla/{site}/stats/advisory/*`) before and after each level.

Every level uses the same vehicle ids (`g{k}-{i}`): with fresh ids per level, zenohd's cost
per message grew with every level (measured: a router CPU time 3x higher for the same 400
vehicles after two bigger levels, which then failed), so the levels were not independent.

A level (mode, N) is *served* when: p99 latency < 100 ms; no counted fix lost (every fix left
unanswered was replaced by a newer one of the same vehicle, and the service's `superseded`
counter accounts for at least as many: a fix dropped on the way would look superseded to the
receiver, but not to the service); the service rejected nothing else; and the generators
offered at least 95 % of the nominal rate (else the generator, not the service, was the limit
and the level is reported as not served). The search doubles N from `--search-from` while
served (or halves it while not), then bisects between the largest served and the smallest
failed N until they are within 10 %.
"""

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import click
import zenoh

from scenarios import PAPER_CORRIDOR
from services.common.signal_timing import spat_from_plan
from services.common.zenoh_io import put_model
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import ServiceStats, decode, keys
from services.contract.scenario import load_scenario

SITE = "bench"
P99_LIMIT_MS = 100.0
MIN_OFFERED = 0.95
SPAT_PERIOD_S = 0.5
START_TIMEOUT_S = 60.0
IDLE_CPU = 0.1
"""Router + replicas count as idle under this fraction of one core (between levels)."""

ROUTER_SCRIPT = """
import signal, sys, threading, zenoh
conf = zenoh.Config.from_file(sys.argv[1])
done = threading.Event()
signal.signal(signal.SIGTERM, lambda *a: done.set())
signal.signal(signal.SIGINT, lambda *a: done.set())
with zenoh.open(conf):
    print("router up", flush=True)
    done.wait()
"""
"""The fallback router: a router-mode Zenoh session, independent of tla's code."""


def find_zenohd() -> str | None:
    """A `zenohd` binary on PATH or in ~/.cargo/bin, if any."""
    found = shutil.which("zenohd")
    if found:
        return found
    cargo = Path.home() / ".cargo" / "bin" / "zenohd"
    return str(cargo) if cargo.is_file() and os.access(cargo, os.X_OK) else None


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process so far, s (Linux /proc; None elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def percentile(sorted_values: list[float], q: float) -> float | None:
    """The q-quantile (0..1) of sorted values, nearest rank; None if empty."""
    if not sorted_values:
        return None
    rank = max(1, math.ceil(q * len(sorted_values)))
    return sorted_values[rank - 1]


@dataclass
class Child:
    """A process this bench started; stopped with SIGINT, then killed if it lingers."""

    name: str
    proc: subprocess.Popen[str]

    def stop(self, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait(5.0)


@dataclass
class Setup:
    """What a run uses."""

    workers: int = 1
    shards: int = 1
    loadgens: int = 1
    duration_s: float = 4.0
    warmup_s: float = 1.5
    drain_s: float = 1.0
    router: str = "auto"


@dataclass
class Bench:
    """The router, the active map and the SPaT feed; advisories per mode; levels."""

    setup: Setup
    stack: ExitStack
    workdir: Path
    endpoint: str = field(init=False)
    router_label: str = field(init=False)
    session: zenoh.Session = field(init=False)
    children: list[Child] = field(default_factory=list)
    level_count: int = 0

    def __post_init__(self) -> None:
        port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self._start_router()
        self.session = self._client_session()
        self.stack.callback(self.session.close)
        self._start_spat_feed()
        self.spawn(
            "activemap",
            [
                *self._tla(),
                "activemap",
                "--map",
                str(PAPER_CORRIDOR),
                "--db",
                ":memory:",
                "--instance",
                "bench-map",
                *self._zenoh_flags(),
            ],
        )
        self.wait_alive("activemap", "bench-map")

    # -- processes ---------------------------------------------------------------------

    def _tla(self) -> list[str]:
        return [sys.executable, "-c", "from services.cli import main; main()"]

    def _zenoh_flags(self) -> list[str]:
        return ["--site", SITE, "--connect", self.endpoint, "--zenoh-mode", "client"]

    def spawn(self, name: str, args: list[str], **kw: Any) -> Child:
        env = {k: v for k, v in os.environ.items() if not k.startswith("TLA_")}
        env.setdefault("TLA_LOG_LEVEL", "WARNING")
        kw.setdefault("stdin", subprocess.DEVNULL)
        proc = subprocess.Popen(args, env=env, text=True, **kw)
        child = Child(name, proc)
        self.children.append(child)
        self.stack.callback(child.stop)
        return child

    def _start_router(self) -> None:
        config = self.workdir / "router.json5"
        config.write_text(
            json.dumps(
                {
                    "mode": "router",
                    "listen": {"endpoints": [self.endpoint]},
                    "scouting": {"multicast": {"enabled": False}},
                }
            )
        )
        zenohd = find_zenohd() if self.setup.router in ("auto", "zenohd") else None
        if self.setup.router == "zenohd" and zenohd is None:
            raise click.ClickException("--router zenohd: no zenohd on PATH or in ~/.cargo/bin")
        if zenohd is not None:
            self.router_label = f"zenohd ({zenohd})"
            self.spawn(
                "router",
                [zenohd, "-c", str(config)],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        else:
            self.router_label = (
                "python router-mode zenoh session (no zenohd binary found)"
                if self.setup.router == "auto"
                else "python router-mode zenoh session"
            )
            self.spawn(
                "router",
                [sys.executable, "-c", ROUTER_SCRIPT, str(config)],
                stdout=subprocess.DEVNULL,
            )

    def _client_session(self) -> zenoh.Session:
        conf = build_config(ZenohSettings(connect=[self.endpoint], mode="client"))
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                return zenoh.open(conf)
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def _start_spat_feed(self) -> None:
        scenario = load_scenario(PAPER_CORRIDOR)
        stop = threading.Event()

        def feed() -> None:
            while not stop.is_set():
                t = time.time()
                for sig in scenario.signals:
                    key = keys.SPAT_INGEST.key(site=SITE, signal=sig.id)
                    put_model(self.session, key, spat_from_plan(sig.id, sig.plan(), t))
                stop.wait(SPAT_PERIOD_S)

        thread = threading.Thread(target=feed, name="bench-spat", daemon=True)
        thread.start()
        self.stack.callback(thread.join, 5.0)
        self.stack.callback(stop.set)

    def wait_alive(self, service: str, instance: str) -> None:
        key = keys.ALIVE_SERVICE.key(site=SITE, service=service, instance=instance)
        deadline = time.monotonic() + START_TIMEOUT_S
        while not any(r.ok is not None for r in self.session.liveliness().get(key, timeout=1.0)):
            if time.monotonic() > deadline:
                raise click.ClickException(f"{service} {instance} did not start")
            for child in self.children:
                if child.proc.poll() is not None:
                    raise click.ClickException(f"{child.name} exited with {child.proc.returncode}")
            time.sleep(0.1)

    @contextmanager
    def advisories(self, mode: str) -> Iterator[list[str]]:
        """Advisory replicas of `mode` (one per shard), stopped on exit."""
        shards = self.setup.shards
        names = [f"bench-{mode}-{k}" for k in range(shards)]
        started = [
            self.spawn(
                name,
                [
                    *self._tla(),
                    "advisory",
                    "--mode",
                    mode,
                    "--shard",
                    f"{k}/{shards}",
                    "--workers",
                    str(self.setup.workers),
                    "--vehicle-timeout",
                    "5",
                    "--instance",
                    name,
                    *self._zenoh_flags(),
                ],
            )
            for k, name in enumerate(names)
        ]
        try:
            for name in names:  # declared last, after the subscribers: the router knows them
                self.wait_alive("advisory", name)
            yield names
        finally:
            for child in started:
                child.stop()
                self.children.remove(child)

    # -- levels --------------------------------------------------------------------------

    def stats(self, names: list[str]) -> dict[str, ServiceStats]:
        out: dict[str, ServiceStats] = {}
        for reply in self.session.get(
            keys.STATS.wildcard(site=SITE, service="advisory"), timeout=5.0
        ):
            if reply.ok is None:
                continue
            s = decode(ServiceStats, reply.ok.payload.to_bytes(), str(reply.ok.encoding))
            if s.instance in names:
                out[s.instance] = s
        return out

    def settle(self, names: list[str], quiet_s: float = 1.0, limit_s: float = 60.0) -> float:
        """Wait until the replicas have published nothing for `quiet_s` and the router and
        replicas are idle (together under `IDLE_CPU` of a core over `quiet_s`): a backlog
        from an overloaded level would otherwise spill into the next (measured: zenohd kept
        burning a core for many seconds after an overload). Returns the time waited, s."""
        start = time.monotonic()
        pids = [c.proc.pid for c in self.children if c.name in (*names, "router")]
        last: tuple[int, ...] = ()
        changed = start
        cpu_at = (start, sum(cpu_seconds(p) or 0.0 for p in pids))
        idle = False
        while time.monotonic() - start < limit_s:
            now_stats = self.stats(names)
            counts = tuple(
                now_stats[n].accepted.get("vehicle-advisory", 0) if n in now_stats else -1
                for n in names
            )
            now = time.monotonic()
            if counts != last:
                last, changed = counts, now
            if now - cpu_at[0] >= quiet_s:
                cpu = sum(cpu_seconds(p) or 0.0 for p in pids)
                idle = (cpu - cpu_at[1]) / (now - cpu_at[0]) < IDLE_CPU
                cpu_at = (now, cpu)
            if idle and now - changed >= quiet_s:
                break
            time.sleep(0.2)
        return round(time.monotonic() - start, 2)

    def _loadgen(self, role: str, *args: str) -> Child:
        command = [sys.executable, "-m", "services.advisory.bench_loadgen", role]
        command += ["--connect", self.endpoint, "--site", SITE, *args]
        return self.spawn(f"loadgen-{role}", command, stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    @staticmethod
    def _await_ready(child: Child) -> None:
        assert child.proc.stdout is not None
        if child.proc.stdout.readline().strip() != "ready":
            raise click.ClickException(f"{child.name} did not start")

    @staticmethod
    def _send_time(child: Child, wall_time: float) -> None:
        assert child.proc.stdin is not None
        child.proc.stdin.write(f"{wall_time!r}\n")
        child.proc.stdin.flush()  # communicate() closes it

    def level(self, mode: str, names: list[str], n: int) -> dict[str, Any]:
        """Run N vehicles against the replicas `names`; the level's result."""
        self.level_count += 1
        setup = self.setup
        before = self.stats(names)
        watched = {c.name: c.proc.pid for c in self.children if c.name in (*names, "router")}
        cpu_before = {name: cpu_seconds(pid) for name, pid in watched.items()}
        receiver = self._loadgen("receive")
        gens = min(setup.loadgens, n)
        sizes = [n // gens + (1 if k < n % gens else 0) for k in range(gens)]
        publishers = [
            self._loadgen(
                "publish",
                "--vehicles",
                str(size),
                "--prefix",
                f"g{k}-",
                "--warmup",
                str(setup.warmup_s),
                "--duration",
                str(setup.duration_s),
            )
            for k, size in enumerate(sizes)
        ]
        for child in (receiver, *publishers):
            self._await_ready(child)
        start_at = time.time() + 0.3
        stop_at = start_at + setup.warmup_s + setup.duration_s + setup.drain_s
        for child in publishers:
            self._send_time(child, start_at)
        self._send_time(receiver, stop_at)
        docs = [self._result(child, stop_at) for child in publishers]
        received = self._result(receiver, stop_at)
        settle_s = self.settle(names, quiet_s=min(1.0, setup.drain_s))
        after = self.stats(names)
        result = summarise(mode, n, docs, received, before, after)
        result["settle_s"] = settle_s
        cpu = {}
        for name, pid in watched.items():
            start, end = cpu_before[name], cpu_seconds(pid)
            if start is not None and end is not None:
                cpu[name] = round(end - start, 2)
        puts = sum(d["puts"] for d in docs)
        advisory_cpu = sum(v for k, v in cpu.items() if k in names)
        result["cpu_s"] = {
            **cpu,
            "publishers": round(sum(d["cpu_s"] for d in docs), 2),
            "receiver": received["cpu_s"],
        }
        result["advisory_cpu_us_per_fix"] = round(advisory_cpu / puts * 1e6, 1) if puts else None
        return result

    def _result(self, child: Child, stop_at: float) -> dict[str, Any]:
        out, _ = child.proc.communicate(timeout=max(stop_at - time.time(), 0.0) + 60.0)
        self.children.remove(child)
        if child.proc.returncode != 0:
            raise click.ClickException(f"{child.name} failed ({child.proc.returncode})")
        return dict(json.loads(out.splitlines()[-1]))


def _delta(before: dict[str, ServiceStats], after: dict[str, ServiceStats]) -> dict[str, int]:
    """Rejections by `pattern/reason` during a level, summed over the replicas."""
    out: dict[str, int] = {}
    for name, late in after.items():
        early = before.get(name)
        for pattern, by_reason in late.rejected.items():
            for reason, count in by_reason.items():
                old = early.rejected.get(pattern, {}).get(reason, 0) if early else 0
                if count > old:
                    out[f"{pattern}/{reason}"] = out.get(f"{pattern}/{reason}", 0) + count - old
    return out


def summarise(  # noqa: PLR0917
    mode: str,
    n: int,
    docs: list[dict[str, Any]],
    received: dict[str, Any],
    before: dict[str, ServiceStats],
    after: dict[str, ServiceStats],
) -> dict[str, Any]:
    """One level's result: the publishers' counted fixes matched with the receiver's advisories
    (answered, superseded by an answered later fix of the vehicle, or lost), the latencies of
    the answered ones, and the counters' change."""
    answered = {v: dict(pairs) for v, pairs in received["answered"].items()}
    latencies: list[float] = []
    counted = superseded = lost = 0
    for doc in docs:
        for vehicle, stamps in doc["counted"].items():
            mine = answered.get(vehicle, {})
            last = max(mine, default=-math.inf)
            counted += len(stamps)
            for t in stamps:
                if t in mine:
                    latencies.append(round(mine[t] * 1e3, 3))
                elif t < last:
                    superseded += 1
                else:
                    lost += 1
    latencies.sort()
    nominal = sum(d["nominal"] for d in docs)
    rejected = _delta(before, after)
    superseded_service = rejected.pop("vehicle-gps/superseded", 0)
    p99 = percentile(latencies, 0.99)
    offered = round(counted / nominal, 4) if nominal else 0.0
    served = (
        bool(latencies)
        and p99 is not None
        and p99 < P99_LIMIT_MS
        and lost == 0
        and superseded <= superseded_service
        and not rejected
        and offered >= MIN_OFFERED
    )
    return {
        "mode": mode,
        "vehicles": n,
        "fixes": counted,
        "answered": len(latencies),
        "superseded": superseded,
        "superseded_by_service": superseded_service,
        "superseded_fraction": round(superseded / counted, 4) if counted else 0.0,
        "lost": lost,
        "other_rejections": rejected,
        "offered_fraction": offered,
        "p50_ms": percentile(latencies, 0.5),
        "p99_ms": p99,
        "max_ms": latencies[-1] if latencies else None,
        "publish_lag_max_ms": max(d["publish_lag_ms"]["max"] for d in docs),
        "served": served,
    }


def search(bench: Bench, mode: str, names: list[str], start: int, limit: int) -> dict[str, Any]:
    """Largest N served: from `start`, double while served (up to `limit`), or halve while not;
    then bisect between the largest served and the smallest failed N to within 10 %."""
    trail: list[dict[str, Any]] = []

    def ok(n: int) -> bool:
        result = bench.level(mode, names, n)
        trail.append(result)
        return bool(result["served"])

    lo, hi = 0, None  # largest N served, smallest N failed
    n = start
    while hi is None and n <= limit:  # double while served
        if ok(n):
            lo, n = n, n * 2
        else:
            hi = n
    while hi is not None and lo == 0 and hi > 1:  # halve while failed
        n = hi // 2
        if ok(n):
            lo = n
        else:
            hi = n
    while hi is not None and lo and hi - lo > max(1, lo // 10):  # bisect
        mid = (lo + hi) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid
    out: dict[str, Any] = {"max_served": lo, "first_failed": hi, "trail": trail}
    if hi is None:
        out["capped_at"] = limit
    return out


def run_bench(
    setup: Setup,
    levels: dict[str, list[int]],
    search_from: dict[str, int] | None,
    search_limit: int = 16_000,
) -> dict[str, Any]:
    """Start everything, run the levels (and searches) per mode, stop everything."""
    result: dict[str, Any] = {
        "cores": os.cpu_count(),
        "setup": {
            "workers": setup.workers,
            "shards": setup.shards,
            "loadgens": setup.loadgens,
            "duration_s": setup.duration_s,
            "warmup_s": setup.warmup_s,
            "drain_s": setup.drain_s,
            "rate_hz": 10.0,
        },
        "criteria": f"p99 < {P99_LIMIT_MS:g} ms, no fix lost (only superseded by the service's "
        f"mailbox), no other rejection, >= {MIN_OFFERED:.0%} of the nominal rate offered",
    }
    with ExitStack() as stack, tempfile.TemporaryDirectory(prefix="tla-bench-") as tmp:
        bench = Bench(setup, stack, Path(tmp))
        result["router"] = bench.router_label
        for mode, ns in levels.items():
            with bench.advisories(mode) as names:
                mode_result: dict[str, Any] = {"levels": [bench.level(mode, names, n) for n in ns]}
                if search_from is not None and mode in search_from:
                    mode_result["search"] = search(
                        bench, mode, names, search_from[mode], search_limit
                    )
                result[mode] = mode_result
    return result


def _levels(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise click.BadParameter(f"{text!r}: expected comma-separated integers") from exc
    if any(v < 1 for v in values):
        raise click.BadParameter(f"{text!r}: vehicle counts must be >= 1")
    return values


def _print_text(result: dict[str, Any]) -> None:
    click.echo(f"router: {result['router']}; setup {result['setup']}")
    for mode in ("mtla", "nmpc"):
        if mode not in result:
            continue
        for lv in [*result[mode]["levels"], *result[mode].get("search", {}).get("trail", [])]:
            click.echo(
                f"{mode} N={lv['vehicles']:>5}: p50 {lv['p50_ms']} ms, p99 {lv['p99_ms']} ms, "
                f"answered {lv['answered']}/{lv['fixes']}, superseded {lv['superseded']}, "
                f"lost {lv['lost']}, offered {lv['offered_fraction']:.0%}, "
                f"{'served' if lv['served'] else 'NOT served'}"
            )
        if "search" in result[mode]:
            click.echo(f"{mode}: largest N served {result[mode]['search']['max_served']}")


@click.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option(
    "--modes",
    default="mtla,nmpc",
    show_default=True,
    help="Advice modes to measure, comma-separated.",
)
@click.option("--mtla-levels", default="1,100,1000", show_default=True, help="Fleet sizes.")
@click.option("--nmpc-levels", default="1,50,200", show_default=True, help="Fleet sizes.")
@click.option("--search/--no-search", default=True, show_default=True, help="Find the largest N.")
@click.option("--mtla-search-from", type=click.IntRange(min=1), default=500, show_default=True)
@click.option("--nmpc-search-from", type=click.IntRange(min=1), default=50, show_default=True)
@click.option(
    "--duration",
    type=click.FloatRange(min=0.2),
    default=4.0,
    show_default=True,
    help="Measured seconds per level.",
)
@click.option("--warmup", type=click.FloatRange(min=0.0), default=1.5, show_default=True)
@click.option(
    "--drain",
    type=click.FloatRange(min=0.1),
    default=1.0,
    show_default=True,
    help="Seconds to wait for late advisories after each level (and of quiet before the next).",
)
@click.option("--workers", type=click.IntRange(min=0), default=1, show_default=True)
@click.option("--shards", type=click.IntRange(min=1), default=1, show_default=True)
@click.option("--loadgens", type=click.IntRange(min=1), default=1, show_default=True)
@click.option(
    "--router",
    type=click.Choice(["auto", "zenohd", "python"]),
    default="auto",
    show_default=True,
    help="zenohd if found (auto), or the Python router-mode session.",
)
def e2e(  # noqa: PLR0917 (click passes options as arguments)
    as_json: bool,
    modes: str,
    mtla_levels: str,
    nmpc_levels: str,
    search: bool,
    mtla_search_from: int,
    nmpc_search_from: int,
    duration: float,
    warmup: float,
    drain: float,
    workers: int,
    shards: int,
    loadgens: int,
    router: str,
) -> None:
    """End-to-end latency and capacity of the advisory service through a Zenoh router."""
    wanted = [m.strip() for m in modes.split(",") if m.strip()]
    unknown = [m for m in wanted if m not in ("mtla", "nmpc")]
    if unknown or not wanted:
        raise click.BadParameter(f"{modes!r}: modes are mtla and nmpc", param_hint="'--modes'")
    levels = {"mtla": _levels(mtla_levels), "nmpc": _levels(nmpc_levels)}
    levels = {m: levels[m] for m in wanted}
    starts = {"mtla": mtla_search_from, "nmpc": nmpc_search_from} if search else None
    setup = Setup(workers, shards, loadgens, duration, warmup, drain, router=router)
    result = run_bench(setup, levels, starts)
    if as_json:
        click.echo(json.dumps(result))
    else:
        _print_text(result)
