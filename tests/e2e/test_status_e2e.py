"""`tla status` as a subprocess against the e2e deployment."""

import json
import subprocess

import pytest

from .conftest import Deployment
from .outside import TLA

pytestmark = pytest.mark.zenoh


def test_status_lists_the_shards_and_the_active_map(deployment: Deployment) -> None:
    args = [str(TLA), "status", "--site", "quiet", "--connect", deployment.outside.endpoint]
    result = subprocess.run(
        [*args, "--json"],
        check=False,
        env=deployment.env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    services = doc["services"]
    assert sorted(services) == ["activemap", "advisory"]
    assert sorted(services["advisory"]) == ["shard-0", "shard-1"]
    assert list(services["activemap"]) == ["map-quiet"]
    for by_instance in services.values():
        for inst in by_instance.values():
            assert inst["alive"] is True and inst["stats"]["instance"] in by_instance
    text = subprocess.run(
        args, check=False, env=deployment.env, capture_output=True, text=True, timeout=30
    )
    assert text.returncode == 0
    assert "advisory:\n  shard-0 (alive)\n" in text.stdout
