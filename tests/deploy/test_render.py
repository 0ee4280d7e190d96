"""deploy/zenoh: the committed router and client configurations are what render.py makes of
the dev credentials, load with Zenoh's own configuration types, and refuse bad rosters."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from .spec import ZENOH_DIR

RENDER = ZENOH_DIR / "render.py"


def run_render(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(RENDER), *args], capture_output=True, text=True, check=False
    )


def test_committed_files_are_the_rendering_of_the_dev_credentials() -> None:
    out = run_render("--check")
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("path", sorted(ZENOH_DIR.glob("*.json5")), ids=lambda p: p.name)
def test_configs_load_with_zenoh_config_types(path: Path) -> None:
    conf = zenoh.Config.from_file(str(path))  # deny_unknown_fields: a typo fails here
    mode = json.loads(conf.get_json("mode"))
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    if path.name.startswith("router"):
        assert mode == "router"
        acl = json.loads(conf.get_json("access_control"))
        assert acl["enabled"] is True and acl["default_permission"] == "deny"
        rules = {r["id"] for r in acl["rules"]}
        subjects = {s["id"] for s in acl["subjects"]}
        for policy in acl["policies"]:
            assert set(policy["rules"]) <= rules and set(policy["subjects"]) <= subjects
        assert not any("delete" in r["messages"] for r in acl["rules"]), "nobody may delete"
    else:
        assert mode == "client"
        user = json.loads(conf.get_json("transport/auth/usrpwd/user"))
        assert path.name == f"client-{user}.json5"


def test_tls_rendering_binds_users_to_certificates(tmp_path: Path) -> None:
    out = run_render(
        "--credentials", str(ZENOH_DIR / "credentials.dev.txt"), "--tls", "--out", str(tmp_path)
    )
    assert out.returncode == 0, out.stderr
    router = zenoh.Config.from_file(str(tmp_path / "router-tls.json5"))
    assert json.loads(router.get_json("listen/endpoints")) == ["tls/[::]:7447"]
    assert json.loads(router.get_json("transport/link/tls/enable_mtls")) is True
    for subject in json.loads(router.get_json("access_control/subjects")):
        assert subject["cert_common_names"] == subject["usernames"]
    client = zenoh.Config.from_file(str(tmp_path / "client-vehicle-ego.tls.json5"))
    assert json.loads(client.get_json("connect/endpoints")) == ["tls/router:7447"]
    cert = json.loads(client.get_json("transport/link/tls/connect_certificate"))
    assert cert == "/etc/tla/tls/vehicle-ego.pem"


@pytest.mark.parametrize(
    ("roster", "message"),
    [
        ("activemap:pw\nactivemap:pw2\n", "given twice"),
        ("driver-x:pw\n", "unknown role 'driver'"),
        ("vehicle-:pw\n", "vehicle-<vehicle id>"),
        ("hmi\n", "expected user:password"),
        ("vehicle-a/b:pw\n", "only letters"),
        ("\n\n", "no users"),
    ],
)
def test_bad_credentials_are_refused_naming_the_line(
    tmp_path: Path, roster: str, message: str
) -> None:
    creds = tmp_path / "creds.txt"
    creds.write_text(roster)
    out = run_render("--credentials", str(creds), "--out", str(tmp_path / "out"))
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert not (tmp_path / "out").exists()
