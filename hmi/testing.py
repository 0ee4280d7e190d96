"""Test support: an HMI on a free port, fed over real Zenoh by a session the test publishes with.

`LiveHmi` opens a Zenoh peer listening on a free loopback port (the "network": what a test,
the simulator or the active map publishes with), starts the HMI app in a thread
(`hmi.server.HmiThread`) with its own Zenoh session connected to that peer, and can restart the
HMI on the same HTTP port. `HmiSite` is what a test sees: the base URL, the publishing session,
the site id and `restart()`; a fixture built on `tla demo` yields the same thing.

`key_for` / `publish` put a contract message on its key (`services.contract.keys`).
"""

import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType

import zenoh

from hmi.app import create_app
from hmi.sample_data import CorridorSample, Patch, ScriptedDrive
from hmi.server import HmiThread
from hmi.settings import HmiSettings
from services.common.zenoh_io import put_model
from services.common.zenoh_setup import ZenohSettings, build_config
from services.contract import (
    Advisory,
    CanSample,
    FrictionProfile,
    GpsSample,
    Road,
    SignalState,
    keys,
)
from services.contract.models import Contract


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago."""
    with socket.socket() as sock:
        sock.bind((host, 0))
        port: int = sock.getsockname()[1]
        return port


def key_for(site: str, message: Contract) -> str:
    """The key a map or vehicle message is published on."""
    match message:
        case Road():
            return keys.MAP_ROAD.key(site=site, road=message.road_id)
        case SignalState():
            return keys.MAP_SIGNAL.key(site=site, signal=message.signal_id)
        case FrictionProfile():
            return keys.MAP_FRICTION.key(site=site, road=message.road_id)
        case GpsSample():
            return keys.VEHICLE_GPS.key(site=site, vehicle=message.vehicle_id)
        case CanSample():
            return keys.VEHICLE_CAN.key(site=site, vehicle=message.vehicle_id)
        case Advisory():
            return keys.VEHICLE_ADVISORY.key(site=site, vehicle=message.vehicle_id)
    raise TypeError(f"no HMI key for {type(message).__name__}")


def publish(session: zenoh.Session, site: str, *messages: Contract) -> None:
    """Put each message on its key with its contract encoding."""
    for message in messages:
        put_model(session, key_for(site, message), message)


def wait_until(
    predicate: Callable[[], object], timeout_s: float = 10.0, what: str = "condition"
) -> None:
    """Poll `predicate` every 50 ms until truthy; raise AssertionError naming `what`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@dataclass
class HmiSite:
    """A running HMI as a test sees it."""

    base_url: str
    session: zenoh.Session
    site: str
    restart: Callable[[], None]

    def publish(self, *messages: Contract) -> None:
        """Publish contract messages on the site's keys."""
        publish(self.session, self.site, *messages)


class LiveHmi:
    """A Zenoh peer to publish with and an HMI connected to it, on loopback."""

    def __init__(self, site: str = "demo", **settings: object) -> None:
        self.site = site
        self.zenoh_port = free_port()
        self._extra = settings
        self.session = zenoh.open(
            build_config(ZenohSettings(listen=[f"tcp/127.0.0.1:{self.zenoh_port}"]))
        )
        self.thread: HmiThread | None = None
        self.http_port = 0

    def settings(self) -> HmiSettings:
        """The HMI's settings: connected to the test peer, multicast off."""
        return HmiSettings.model_validate(
            {
                "site": self.site,
                "http": f"127.0.0.1:{self.http_port}",
                "zenoh": ZenohSettings(connect=[f"tcp/127.0.0.1:{self.zenoh_port}"]),
                **self._extra,
            }
        )

    def start(self) -> HmiSite:
        """Start the HMI (again, on the same HTTP port after `stop`)."""
        self.thread = HmiThread(create_app(self.settings()), "127.0.0.1", self.http_port).start()
        self.http_port = self.thread.port
        return self.site_handle()

    def stop(self) -> None:
        """Stop the HMI (the publishing session stays)."""
        if self.thread is not None:
            self.thread.stop()
            self.thread = None

    def restart(self) -> None:
        """Stop the HMI and start a fresh one on the same port."""
        self.stop()
        self.start()

    def site_handle(self) -> HmiSite:
        """The `HmiSite` of this HMI."""
        return HmiSite(
            base_url=f"http://127.0.0.1:{self.http_port}",
            session=self.session,
            site=self.site,
            restart=self.restart,
        )

    def close(self) -> None:
        """Stop the HMI and close the publishing session."""
        self.stop()
        self.session.close()  # type: ignore[no-untyped-call]

    def __enter__(self) -> HmiSite:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


@dataclass(frozen=True)
class ScriptedVehicle:
    """A vehicle of a `Feeder`: its drive, when it enters (site time, s), and whether its
    advisories carry an NMPC-like profile."""

    vehicle_id: str
    drive: ScriptedDrive
    enter_at_s: float = 0.0
    with_profile: bool = False
    reason: str = "ok"
    """Advisory reason; anything but ok publishes warning none (no advice)."""
    silent_from_s: float | None = None
    """Site time from which the vehicle stops publishing (its data goes stale), s."""


class Feeder:
    """Publishes a corridor like the active map and scripted vehicles would: signal states
    each `signal_period_s`, road and friction each 5 s, and per vehicle GPS, CAN and an
    advisory at `hz`. Site time is simulated: it starts at `t0_s` and runs in real time.

    `replay(t_end)` first publishes the history up to `t_end` at once (coarser), so a picture
    has trajectories and past phases without waiting for them.
    """

    def __init__(
        self,
        session: zenoh.Session,
        site: str,
        sample: CorridorSample,
        vehicles: list[ScriptedVehicle],
        *,
        hz: float = 10.0,
        signal_period_s: float = 1.0,
        patches: tuple[Patch, ...] = (Patch(700.0, 850.0, 0.45), Patch(850.0, 900.0, 0.6)),
    ) -> None:
        self.session = session
        self.site = site
        self.sample = sample
        self.vehicles = vehicles
        self.hz = hz
        self.signal_period_s = signal_period_s
        self.patches = patches
        self.paused = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._start = 0.0

    def site_time(self) -> float:
        """Simulated site time now, s."""
        return self._t0 + (time.monotonic() - self._start)

    def publish_map(self, t: float) -> None:
        """Road, friction and every signal's state at site time `t`."""
        publish(
            self.session, self.site, self.sample.road, self.sample.friction(t, patches=self.patches)
        )
        publish(self.session, self.site, *self.sample.signal_states(t))

    def publish_vehicles(self, t: float) -> None:
        """Each vehicle's GPS, CAN and advisory at site time `t` (if on the road)."""
        for sv in self.vehicles:
            st = sv.drive.at(t - sv.enter_at_s)
            if st is None or (sv.silent_from_s is not None and t >= sv.silent_from_s):
                continue
            profile = sv.drive.profile(st.t_s) if sv.with_profile else None
            publish(
                self.session,
                self.site,
                self.sample.gps(sv.vehicle_id, t, st.s_m, st.v_mps),
                self.sample.can(sv.vehicle_id, t, st.v_mps, st.a_mps2),
                self.sample.advisory(
                    sv.vehicle_id,
                    t,
                    st.s_m,
                    st.warning if sv.reason == "ok" else "none",
                    reason=sv.reason,
                    v_mps=st.v_mps,
                    v_ref_mps=st.v_ref_mps,
                    a_ref_mps2=st.a_mps2,
                    profile=profile,
                    mode="nmpc" if sv.with_profile else "mtla",
                ),
            )

    def replay(self, t_end: float, step_s: float = 0.5) -> None:
        """Publish the history from 0 to `t_end` (site time, s) now."""
        t = 0.0
        while t < t_end:
            if t % 5.0 < step_s:
                self.publish_map(t)
            self.publish_vehicles(t)
            t += step_s
            time.sleep(0.001)

    def start(self, t0_s: float = 0.0) -> "Feeder":
        """Publish live from site time `t0_s` on, in a thread."""
        self._t0, self._start = t0_s, time.monotonic()
        self._thread = threading.Thread(target=self._run, name="hmi-feeder", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        next_map = 0.0
        while not self._stop.wait(1.0 / self.hz):
            if self.paused.is_set():
                continue
            t = self.site_time()
            if t >= next_map:
                self.publish_map(t)
                next_map = t + self.signal_period_s
            self.publish_vehicles(t)

    def stop(self) -> None:
        """Stop publishing."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)


class SimClock:
    """A simulated site clock for publishers: starts at `t0` s and runs in real time."""

    def __init__(self, t0: float = 0.0) -> None:
        self.t0 = t0
        self.start = time.monotonic()

    def now(self) -> float:
        """Site time now, s."""
        return self.t0 + (time.monotonic() - self.start)


class LiveVehicle:
    """Publishes the map each second and, at 10 Hz, a vehicle's GPS, CAN and an advisory
    whose `warning` and `reason` the test sets."""

    def __init__(
        self,
        site: HmiSite,
        corridor: CorridorSample,
        clock: SimClock,
        vehicle_id: str,
        *,
        s0_m: float = 100.0,
        v_mps: float = 11.0,
    ) -> None:
        self.site, self.corridor, self.clock = site, corridor, clock
        self.vehicle_id, self.s0_m, self.v_mps = vehicle_id, s0_m, v_mps
        self.warning, self.reason = "none", "ok"
        self.t_start = clock.now()
        self.paused = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def s_at(self, t: float) -> float:
        """Abscissa at site time `t`, m (constant speed from `s0_m`)."""
        return min(self.s0_m + self.v_mps * (t - self.t_start), self.corridor.road.length_m)

    def _run(self) -> None:
        next_map = 0.0
        while not self._stop.wait(0.1):
            if self.paused.is_set():
                continue
            t = self.clock.now()
            if t >= next_map:
                self.site.publish(self.corridor.road, self.corridor.friction(t))
                self.site.publish(*self.corridor.signal_states(t))
                next_map = t + 1.0
            s = self.s_at(t)
            c = self.corridor
            self.site.publish(
                c.gps(self.vehicle_id, t, s, self.v_mps),
                c.can(self.vehicle_id, t, self.v_mps),
                c.advisory(
                    self.vehicle_id,
                    t,
                    s,
                    self.warning,
                    reason=self.reason,
                    v_mps=self.v_mps,
                    v_ref_mps=self.v_mps + (2.0 if self.warning == "green" else -2.0),
                ),
            )

    def stop(self) -> None:
        """Stop publishing."""
        self._stop.set()
        self._thread.join(2.0)
