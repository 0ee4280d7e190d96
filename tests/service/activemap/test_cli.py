"""`tla activemap` as a subprocess (and `tla demo` refusing a bad file; the running demo is
tested in tests/e2e/test_demo.py), checked by a client that uses only `zenoh`,
`json` and `jsonschema` (the project only writes the schemas, with `tla schema --out`)."""

import json
import subprocess
import time
from pathlib import Path

import jsonschema
import pytest
import zenoh

from tests.support.tla_process import TLA, Process, clean_env
from tests.support.waiting import free_port

pytestmark = pytest.mark.zenoh

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "paper-corridor-4tl.json"


def client(endpoint: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def get_map(session: zenoh.Session, selector: str, want: int) -> list[zenoh.Sample]:
    deadline = time.monotonic() + 10.0
    while True:
        samples = [r.ok for r in session.get(selector, timeout=5.0) if r.ok is not None]
        if len(samples) >= want or time.monotonic() > deadline:
            return samples
        time.sleep(0.05)


def test_activemap_serves_schema_valid_json(tmp_path: Path) -> None:
    env = clean_env(tmp_path / "data")
    subprocess.run([str(TLA), "schema", "--out", str(tmp_path / "contract")], env=env, check=True)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    args = ["activemap", "--map", str(SCENARIO), "--listen", endpoint]
    proc = Process([*args, "--db", str(tmp_path / "map.db"), "--instance", "cli"], env)
    try:
        proc.wait_for_line("serving site demo")
        with client(endpoint) as session:
            samples = get_map(session, "tla/demo/map/**", want=6)
            by_key = {str(s.key_expr): s for s in samples}
            assert sorted(by_key) == [
                "tla/demo/map/friction/corridor",
                "tla/demo/map/road/corridor",
                "tla/demo/map/signal/TL1",
                "tla/demo/map/signal/TL2",
                "tla/demo/map/signal/TL3",
                "tla/demo/map/signal/TL4",
            ]
            for key, sample in by_key.items():
                mime, _, schema_name = str(sample.encoding).partition(";")
                assert mime == "application/json"
                model = schema_name.split(".")[1]  # tla.<Model>.v1
                schema_file = tmp_path / "contract" / "schemas" / f"{model}.schema.json"
                schema = json.loads(schema_file.read_text())
                document = json.loads(sample.payload.to_string())
                jsonschema.Draft202012Validator(schema).validate(document)
                assert key.rsplit("/", 1)[1] in (document.get("road_id"), document.get("signal_id"))
            road = json.loads(by_key["tla/demo/map/road/corridor"].payload.to_string())
            assert [s["signal_id"] for s in road["signals"]] == ["TL1", "TL2", "TL3", "TL4"]
            assert road["length_m"] == 1500.0
            signals = [s for k, s in by_key.items() if "/signal/" in k]
            assert all(json.loads(s.payload.to_string())["stale"] is True for s in signals)
            alive = [str(r.ok.key_expr) for r in session.liveliness().get("tla/demo/alive/**")
                     if r.ok is not None]  # fmt: skip
            assert alive == ["tla/demo/alive/activemap/cli"]
        assert proc.interrupt() == 0
        assert (tmp_path / "map.db").exists()
    finally:
        proc.kill()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "cannot read scenario"),
        ("{not json", "is not JSON"),
        ('{"name": "x"}', "origin"),
    ],
)
def test_bad_map_is_refused_before_starting(
    tmp_path: Path, content: str | None, message: str
) -> None:
    path = tmp_path / "map.json"
    if content is not None:
        path.write_text(content)
    result = subprocess.run(
        [str(TLA), "activemap", "--map", str(path), "--db", str(tmp_path / "x.db")],
        env=clean_env(tmp_path / "data"),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2
    assert "--map" in result.stderr and message in result.stderr
    assert not (tmp_path / "x.db").exists()


def test_bad_arguments_are_refused(tmp_path: Path) -> None:
    for extra, name in [
        (["--spat-timeout", "0"], "--spat-timeout"),
        (["--instance", "a/b"], "--instance"),
        (["--site", "has space"], "--site"),
        (["--listen", "nonsense"], "endpoint"),
    ]:
        result = subprocess.run(
            [str(TLA), "activemap", "--map", str(SCENARIO), *extra],
            env=clean_env(tmp_path / "data"),
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert result.returncode == 2, (extra, result.stderr)
        assert name in result.stderr


def test_demo_refuses_a_bad_scenario(tmp_path: Path) -> None:
    result = subprocess.run(
        [str(TLA), "demo", "--scenario", str(tmp_path / "missing.json")],
        env=clean_env(tmp_path / "data"),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2
    assert "--scenario" in result.stderr and "cannot read scenario" in result.stderr
