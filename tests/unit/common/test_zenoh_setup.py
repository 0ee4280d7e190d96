"""Zenoh settings from `TLA_*` variables and flags, and the `zenoh.Config` built from them."""

import json
import os
from pathlib import Path
from typing import Any

import click
import pytest
import zenoh
from click.testing import CliRunner
from pydantic import ValidationError

from services.common.zenoh_setup import (
    ZenohSettings,
    build_config,
    settings_from_cli,
    zenoh_options,
)


@pytest.fixture(autouse=True)
def _no_tla_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each test starts from an environment without `TLA_*` variables."""
    for name in list(os.environ):
        if name.startswith("TLA_"):
            monkeypatch.delenv(name)


def _get(conf: zenoh.Config, key: str) -> Any:
    return json.loads(conf.get_json(key))


def test_defaults() -> None:
    s = ZenohSettings()
    assert (s.connect, s.listen, s.zenoh_config, s.mode, s.multicast) == (
        [],
        [],
        None,
        "peer",
        False,
    )


@pytest.mark.parametrize(
    "value",
    [
        "tcp/a:1,tcp/b:2",
        " tcp/a:1 , tcp/b:2 ",
        "tcp/a:1,,tcp/b:2,",
        '["tcp/a:1", "tcp/b:2"]',
        ' ["tcp/a:1","tcp/b:2"]',
    ],
)
def test_endpoints_from_the_environment(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv("TLA_CONNECT", value)
    monkeypatch.setenv("TLA_LISTEN", value)
    s = ZenohSettings()
    assert s.connect == ["tcp/a:1", "tcp/b:2"]
    assert s.listen == ["tcp/a:1", "tcp/b:2"]


def test_other_settings_from_the_environment(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    conf = tmp_path / "zenoh.json5"
    conf.write_text("{}", encoding="utf-8")
    monkeypatch.setenv("TLA_MODE", "client")
    monkeypatch.setenv("TLA_MULTICAST", "true")
    monkeypatch.setenv("TLA_ZENOH_CONFIG", str(conf))
    monkeypatch.setenv("TLA_CONNECT", "")
    s = ZenohSettings()
    assert (s.mode, s.multicast, s.zenoh_config, s.connect) == ("client", True, conf, [])


@pytest.mark.parametrize(
    ("variable", "value", "named"),
    [
        ("TLA_CONNECT", "localhost:7447", "localhost:7447"),
        ("TLA_CONNECT", "tcp/", "tcp/"),
        ("TLA_LISTEN", "/127.0.0.1:7447", "/127.0.0.1:7447"),
        ("TLA_LISTEN", "tcp/127.0.0.1:7447,oops", "oops"),
        ("TLA_CONNECT", '["tcp/a:1", "b"]', "'b'"),
        ("TLA_CONNECT", '["tcp/a:1"', "connect"),
        ("TLA_CONNECT", "[1, 2]", "connect"),
        ("TLA_MODE", "server", "mode"),
        ("TLA_MULTICAST", "perhaps", "multicast"),
        ("TLA_ZENOH_CONFIG", "/nonexistent/zenoh.json5", "does not exist"),
    ],
)
def test_bad_environment_is_refused(
    monkeypatch: pytest.MonkeyPatch, variable: str, value: str, named: str
) -> None:
    monkeypatch.setenv(variable, value)
    with pytest.raises(ValidationError) as err:
        ZenohSettings()
    assert named in str(err.value)


@pytest.mark.parametrize("endpoint", ["foo", "tcp", "tcp/", "/a:1", ""])
def test_bad_endpoint_refused(endpoint: str) -> None:
    with pytest.raises(ValidationError, match="must look like tcp/HOST:PORT"):
        ZenohSettings(connect=["tcp/127.0.0.1:7447", endpoint])
    with pytest.raises(click.BadParameter, match="must look like tcp/HOST:PORT"):
        settings_from_cli((), (endpoint,), None, None, None)


@pytest.mark.parametrize(
    "endpoint",
    ["tcp/127.0.0.1:7447", "udp/[::1]:7447", "tcp/localhost:0", "unixsock-stream//tmp/z.sock"],
)
def test_good_endpoints(endpoint: str) -> None:
    assert ZenohSettings(listen=[endpoint]).listen == [endpoint]


def test_flags_win_over_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TLA_CONNECT", "tcp/env:1")
    monkeypatch.setenv("TLA_LISTEN", "tcp/env:2")
    monkeypatch.setenv("TLA_MODE", "client")
    monkeypatch.setenv("TLA_MULTICAST", "true")
    s = settings_from_cli(("tcp/flag:1", "tcp/flag:3"), (), None, "peer", False)
    assert s.connect == ["tcp/flag:1", "tcp/flag:3"]
    assert s.listen == ["tcp/env:2"]  # no flag given: the variable stays
    assert (s.mode, s.multicast) == ("peer", False)
    s = settings_from_cli((), (), None, None, None)
    assert (s.connect, s.mode, s.multicast) == (["tcp/env:1"], "client", True)


# --- the click decorator --------------------------------------------------------------------


@click.command()
@click.option("--name", default="x")
@zenoh_options
def show_settings(name: str, zenoh_settings: ZenohSettings) -> None:
    """Print the settings it was given."""
    click.echo(json.dumps({"name": name, **zenoh_settings.model_dump(mode="json")}))


def _run(args: list[str], env: dict[str, str] | None = None) -> tuple[int, str]:
    result = CliRunner().invoke(show_settings, args, env=env)
    return result.exit_code, result.output


def test_zenoh_options_pass_settings_to_the_command() -> None:
    code, out = _run(
        [
            "--name",
            "n",
            "--connect",
            "tcp/a:1",
            "--connect",
            "tcp/b:2",
            "--listen",
            "tcp/127.0.0.1:0",
            "--mode",
            "client",
            "--multicast",
        ]
    )
    assert code == 0, out
    got = json.loads(out)
    assert got["name"] == "n"
    assert got["connect"] == ["tcp/a:1", "tcp/b:2"]
    assert got["listen"] == ["tcp/127.0.0.1:0"]
    assert (got["mode"], got["multicast"]) == ("client", True)


def test_zenoh_options_flags_over_env() -> None:
    env = {"TLA_CONNECT": "tcp/env:1,tcp/env:2", "TLA_MODE": "client", "TLA_MULTICAST": "1"}
    code, out = _run([], env)
    assert code == 0, out
    got = json.loads(out)
    assert (got["connect"], got["mode"], got["multicast"]) == (
        ["tcp/env:1", "tcp/env:2"],
        "client",
        True,
    )
    code, out = _run(["--connect", "tcp/flag:1", "--mode", "peer", "--no-multicast"], env)
    got = json.loads(out)
    assert (got["connect"], got["mode"], got["multicast"]) == (["tcp/flag:1"], "peer", False)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--connect", "bogus"], "must look like tcp/HOST:PORT"),
        (["--mode", "router2"], "--mode"),
        (["--zenoh-config", "/nonexistent.json5"], "--zenoh-config"),
    ],
)
def test_zenoh_options_refuse_bad_flags(args: list[str], message: str) -> None:
    code, out = _run(args)
    assert code == 2
    assert message in out


def test_zenoh_options_keep_the_command_name_and_help() -> None:
    assert show_settings.name == "show-settings"
    result = CliRunner().invoke(show_settings, ["--help"])
    assert "Print the settings it was given." in result.output
    for flag in ("--connect", "--listen", "--zenoh-config", "--mode", "--multicast"):
        assert flag in result.output


# --- build_config ---------------------------------------------------------------------------


def test_build_config_defaults() -> None:
    conf = build_config(ZenohSettings())
    assert _get(conf, "mode") == "peer"
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "connect/endpoints") == []


def test_build_config_sets_mode_endpoints_and_multicast() -> None:
    s = ZenohSettings(
        connect=["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448"],
        listen=["tcp/127.0.0.1:0"],
        mode="client",
        multicast=True,
    )
    conf = build_config(s)
    assert _get(conf, "mode") == "client"
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448"]
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(conf, "scouting/multicast/enabled") is True


def test_build_config_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TLA_CONNECT", "tcp/127.0.0.2:7447,tcp/127.0.0.3:7447")
    monkeypatch.setenv("TLA_MODE", "router")
    conf = build_config(ZenohSettings())
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.2:7447", "tcp/127.0.0.3:7447"]
    assert _get(conf, "mode") == "router"
    assert _get(conf, "scouting/multicast/enabled") is False


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "zenoh.json5"
    path.write_text(text, encoding="utf-8")
    return path


def test_config_file_is_applied_first(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        """{
          // JSON5: comments and unquoted keys
          mode: "client",
          connect: { endpoints: ["tcp/127.0.0.1:7000"] },
          scouting: { multicast: { enabled: true } },
          queries_default_timeout: 1234,
        }""",
    )
    conf = build_config(ZenohSettings(zenoh_config=path))
    assert _get(conf, "queries_default_timeout") == 1234
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:7000"]
    assert _get(conf, "mode") == "client"  # the file says so and no flag overrides it
    assert _get(conf, "scouting/multicast/enabled") is True
    conf = build_config(settings_from_cli(("tcp/127.0.0.1:7001",), (), path, "peer", False))
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:7001"]
    assert _get(conf, "mode") == "peer"
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "queries_default_timeout") == 1234


def test_config_file_silent_on_scouting_keeps_multicast_off(tmp_path: Path) -> None:
    path = _write(tmp_path, '{ listen: { endpoints: ["tcp/127.0.0.1:0"] } }')
    conf = build_config(ZenohSettings(zenoh_config=path))
    assert _get(conf, "mode") == "peer"
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:0"]


def test_environment_wins_over_the_config_file(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    path = _write(tmp_path, '{ mode: "client", scouting: { multicast: { enabled: true } } }')
    monkeypatch.setenv("TLA_ZENOH_CONFIG", str(path))
    monkeypatch.setenv("TLA_MULTICAST", "false")
    conf = build_config(ZenohSettings())
    assert _get(conf, "mode") == "client"
    assert _get(conf, "scouting/multicast/enabled") is False


@pytest.mark.zenoh
def test_zenoh_opens_a_session_with_the_built_config() -> None:
    """The config is one a real Zenoh accepts: a loopback peer, no multicast."""
    session = zenoh.open(build_config(ZenohSettings(listen=["tcp/127.0.0.1:0"])))
    try:
        assert str(session.zid())
    finally:
        session.close()  # type: ignore[no-untyped-call]
