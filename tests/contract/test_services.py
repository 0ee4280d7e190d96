"""Service keys: `alive/{service}/{instance}` tokens of the active map and the advisory
service, and their `stats/{service}/{instance}` counters, schema-valid."""

import json
import subprocess
from pathlib import Path

import zenoh

from services.contract import ServiceStats, keys

from .checks import get_all, schema_valid
from .live import TLA, Target, alive


def test_services_are_alive_and_answer_schema_valid_stats(
    target: Target, operator: zenoh.Session
) -> None:
    for service in ("activemap", "advisory"):
        tokens = alive(operator, target.site, service)
        assert tokens, f"no {service} liveliness token on tla/{target.site}/alive/{service}/*"
        assert all(keys.ALIVE_SERVICE.matches(k) for k in tokens)
    stats = [
        ServiceStats.model_validate(schema_valid("ServiceStats", item))
        for item in get_all(operator, keys.stats_all(target.site))
    ]
    services = {s.service for s in stats}
    assert {"activemap", "advisory"} <= services, services
    for s in stats:
        instance_token = keys.ALIVE_SERVICE.key(
            site=target.site, service=s.service, instance=s.instance
        )
        assert instance_token in alive(operator, target.site, s.service), f"{s.instance} not alive"


def test_health_probe_passes_for_each_service_with_its_own_credentials(
    target: Target, tmp_path: Path
) -> None:
    """`tla health` as the containers run it (client mode, the service's own user when the
    credentials have it, else the operator's), and it fails for a service that is not there."""
    for service, expected in (("activemap", 0), ("advisory", 0), ("no-such-service", 1)):
        user = None
        if target.credentials is not None:
            user = service if service in target.credentials else target.user("operator")
        conf = {"mode": "client", "connect": {"endpoints": [target.endpoint]}}
        if user is not None:
            password = target.credentials[user] if target.credentials else ""
            conf["transport"] = {"auth": {"usrpwd": {"user": user, "password": password}}}
        client_file = tmp_path / f"{service}.json5"
        client_file.write_text(json.dumps(conf))
        out = subprocess.run(
            [str(TLA), "health", "--service", service, "--site", target.site, "--timeout", "3"],
            env={"PATH": "/usr/bin:/bin", "TLA_ZENOH_CONFIG": str(client_file)},
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert out.returncode == expected, f"{service} as {user}: {out.stdout}{out.stderr}"
