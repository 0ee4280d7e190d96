"""Contract tests of a tla-edge deployment through its Zenoh key space (KEYSPACE.md).

    pytest tests/contract                                  # our own deployment (see live.py)
    pytest tests/contract --zenoh tcp/HOST:7447 --site S   # a running one, no authentication
    pytest tests/contract --zenoh tls/HOST:7447 --site S --credentials creds.txt \\
        --tls-ca ca.pem --tls-cert-dir certs/              # with the repository's ACL

`--credentials` is a zenohd `user:password` file holding the users the tests act as: a
`controller`, an `operator` and the vehicles `vehicle-<--vehicle>` and
`vehicle-<--other-vehicle>` (defaults contract-a, contract-b; the dev credentials have them).
Given credentials, the deployment is taken to enforce the repository's access control and the
access-control tests run. `--tls-cert-dir` holds `<user>.pem` and `<user>.key` client
certificates for a router with mutual TLS (`deploy/zenoh/make-certs.sh` issues them).

The tests put SPaT, limits, tyre reports and vehicle samples: point them at a test site
(`--site`), never at a site that guides real drivers. Message times are the wall clock, unless
the site's signals carry times far from it (a simulated clock), which are then followed.
"""

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from services.contract import Road, SignalState, decode, keys

from .live import OwnDeployment, Target, find_zenohd, read_credentials, start_own

pytestmark = pytest.mark.zenoh


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("contract", "tla-edge contract tests")
    group.addoption("--zenoh", default=None, metavar="EP", help="endpoint of a live deployment")
    group.addoption("--site", default="demo", help="site id of the deployment (default demo)")
    group.addoption("--credentials", type=Path, default=None, help="user:password file")
    group.addoption("--tls-ca", type=Path, default=None, help="CA certificate of a TLS router")
    group.addoption("--tls-cert-dir", type=Path, default=None, help="<user>.pem/.key for mTLS")
    group.addoption("--vehicle", default="contract-a", help="vehicle id the tests drive")
    group.addoption("--other-vehicle", default="contract-b", help="a second vehicle id")


def _option(config: pytest.Config, name: str) -> object:
    return config.getoption(name, default=None)


@pytest.fixture(scope="session")
def target(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Target]:
    """The deployment under test: the `--zenoh` one, or our own started for the session."""
    config = request.config
    site = str(_option(config, "--site") or "demo")
    vehicle = str(_option(config, "--vehicle") or "contract-a")
    other = str(_option(config, "--other-vehicle") or "contract-b")
    endpoint = _option(config, "--zenoh")
    if endpoint:
        creds_path = _option(config, "--credentials")
        creds = read_credentials(Path(str(creds_path))) if creds_path else None
        tls_ca, cert_dir = _option(config, "--tls-ca"), _option(config, "--tls-cert-dir")
        yield Target(
            str(endpoint),
            site,
            f"live: {endpoint}" + (" with credentials (ACL)" if creds else " (open)"),
            creds,
            acl=creds is not None,
            vehicle=vehicle,
            other_vehicle=other,
            tls_ca=Path(str(tls_ca)) if tls_ca else None,
            tls_cert_dir=Path(str(cert_dir)) if cert_dir else None,
        )
        return
    zenohd, why = find_zenohd()
    own: OwnDeployment = start_own(
        site, zenohd, tmp_path_factory.mktemp("contract"), vehicle, other
    )
    own.target.label += "" if zenohd else f" — {why}"
    try:
        yield own.target
    finally:
        codes = own.stop()
    # zenohd ends by the signal itself (-SIGINT); the services must exit 0
    assert {n: c for n, c in codes.items() if c != 0 and n != "zenohd"} == {}, codes


def pytest_report_header(config: pytest.Config) -> str:
    """Name the deployment the contract tests will run against."""
    endpoint = _option(config, "--zenoh")
    if endpoint:
        return f"contract tests: live deployment {endpoint}, site {_option(config, '--site')}"
    zenohd, why = find_zenohd()
    router = (
        f"zenohd {zenohd} with deploy/zenoh/router.json5" if zenohd else f"Python router ({why})"
    )
    return f"contract tests: own deployment behind {router}"


@pytest.fixture(scope="session")
def operator(target: Target) -> Iterator[zenoh.Session]:
    with target.open("operator") as session:
        yield session


@pytest.fixture(scope="session")
def controller(target: Target) -> Iterator[zenoh.Session]:
    with target.open("controller") as session:
        yield session


@pytest.fixture(scope="session")
def vehicle(target: Target) -> Iterator[zenoh.Session]:
    with target.open("vehicle") as session:
        yield session


@pytest.fixture(scope="session")
def other_vehicle(target: Target) -> Iterator[zenoh.Session]:
    with target.open("other") as session:
        yield session


@pytest.fixture
def acl(target: Target) -> Target:
    """The target, for tests that need the repository's access control on the router."""
    if not target.acl:
        _, why = find_zenohd()
        pytest.skip(
            f"access control is not enforced by {target.label}: these tests need zenohd "
            f"1.10.2 with deploy/zenoh/router.json5 ({why or 'pass --credentials'})"
        )
    return target


@pytest.fixture(scope="session")
def site_map(target: Target, operator: zenoh.Session) -> tuple[Road, dict[str, SignalState]]:
    """The deployment's first road and its signals, from a get on the map."""
    roads: dict[str, Road] = {}
    signals: dict[str, SignalState] = {}
    for reply in operator.get(keys.map_all(target.site), timeout=10.0):
        assert reply.ok is not None, reply.err.payload.to_string() if reply.err else "error"
        sample = reply.ok
        key = str(sample.key_expr)
        if keys.MAP_ROAD.matches(key):
            roads[key] = decode(Road, sample.payload.to_bytes(), str(sample.encoding))
        elif keys.MAP_SIGNAL.matches(key):
            state = decode(SignalState, sample.payload.to_bytes(), str(sample.encoding))
            signals[state.signal_id] = state
    assert roads, f"no road on {keys.map_all(target.site)}: is the active map of this site up?"
    road = sorted(roads.values(), key=lambda r: r.road_id)[0]
    return road, {s.signal_id: s for s in signals.values() if s.road_id == road.road_id}


@pytest.fixture(scope="session")
def clock_offset(site_map: tuple[Road, dict[str, SignalState]]) -> float:
    """Seconds to add to the wall clock to stay on the site's clock (0 unless simulated)."""
    stamps = [s.timestamp for s in site_map[1].values() if s.timestamp is not None]
    if not stamps or abs(max(stamps) - time.time()) < 60.0:
        return 0.0
    return max(stamps) - time.time()
