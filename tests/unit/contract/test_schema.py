"""`tla schema --out DIR`: one JSON Schema (2020-12) per model and an AsyncAPI 3.0 document.

No PyPI package ships the AsyncAPI 3.0 JSON Schema (it is published on npm only), so the
AsyncAPI document is checked structurally here: version, one channel per key pattern with its
address, parameters and payload reference, operations for every writer and reader, and every
`$ref` resolving.
"""

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner
from jsonschema import Draft202012Validator

from services.cli import cli
from services.contract import (
    MODELS_BY_NAME,
    PAYLOAD_MODELS,
    DecodeError,
    decode,
    encoding_for,
    keys,
)
from services.contract.models import Contract

MODEL_NAMES = sorted(MODELS_BY_NAME)


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What `tla schema --out DIR` wrote (through click's runner)."""
    out = tmp_path_factory.mktemp("contract") / "nested" / "out"
    result = CliRunner().invoke(cli, ["schema", "--out", str(out)])
    assert result.exit_code == 0, result.output
    listed = {Path(line) for line in result.output.split()}
    assert listed == {p for p in out.rglob("*") if p.is_file()}
    return out


@pytest.fixture(scope="module")
def schemas(out_dir: Path) -> dict[str, dict[str, Any]]:
    """Model name -> its JSON Schema, found by the model name in the file name."""
    files = list(out_dir.rglob("*.json"))
    found: dict[str, dict[str, Any]] = {}
    for name in MODEL_NAMES:
        matching = [p for p in files if p.name.split(".")[0] == name]
        assert len(matching) == 1, f"{name}: schema files {matching}"
        found[name] = json.loads(matching[0].read_text(encoding="utf-8"))
    assert len(files) == len(PAYLOAD_MODELS)
    return found


@pytest.fixture(scope="module")
def asyncapi(out_dir: Path) -> dict[str, Any]:
    doc = yaml.safe_load((out_dir / "asyncapi.yaml").read_text(encoding="utf-8"))
    assert isinstance(doc, dict)
    return doc


def test_tla_schema_as_a_subprocess(tmp_path: Path) -> None:
    """The installed console script does the same as the click command."""
    tla = Path(sys.executable).parent / "tla"
    assert tla.exists(), f"console script missing next to {sys.executable} (pip install -e .)"
    proc = subprocess.run(
        [str(tla), "schema", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "asyncapi.yaml").is_file()
    names = sorted(p.name for p in tmp_path.rglob("*.schema.json"))
    assert names == sorted(f"{n}.schema.json" for n in MODEL_NAMES)


def test_tla_schema_requires_out() -> None:
    result = CliRunner().invoke(cli, ["schema"])
    assert result.exit_code == 2
    assert "--out" in result.output


def test_rerun_overwrites(out_dir: Path) -> None:
    result = CliRunner().invoke(cli, ["schema", "--out", str(out_dir)])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_each_schema_is_valid_2020_12(name: str, schemas: dict[str, dict[str, Any]]) -> None:
    schema = schemas[name]
    Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["title"] == name
    assert name in schema["$id"]
    assert schema["type"] == "object"


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_examples_validate_against_their_schema(
    name: str, schemas: dict[str, dict[str, Any]], examples: dict[str, list[Contract]]
) -> None:
    validator = Draft202012Validator(schemas[name])
    for message in examples[name]:
        validator.validate(json.loads(message.model_dump_json()))


def _required_leaves(schema: dict[str, Any]) -> list[str]:
    return list(schema.get("required", []))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_invalid_payloads_do_not_validate(
    name: str, schemas: dict[str, dict[str, Any]], example_data: dict[str, list[dict[str, Any]]]
) -> None:
    validator = Draft202012Validator(schemas[name])
    full = example_data[name][-1]
    assert _required_leaves(schemas[name]), f"{name} has no required field"
    for field in _required_leaves(schemas[name]):
        missing = {k: v for k, v in full.items() if k != field}
        assert not validator.is_valid(missing), f"{name} valid without {field}"
    for field, spec in schemas[name]["properties"].items():
        if spec.get("pattern") == "^[A-Za-z0-9_-]{1,128}$":
            bad = dict(full, **{field: "a/b"})
            assert not validator.is_valid(bad), f"{name}.{field} accepts 'a/b'"
    assert not validator.is_valid([full])
    assert not validator.is_valid(dict(full, **{next(iter(full)): {"nested": True}}))


@pytest.mark.parametrize(
    ("name", "field", "value"),
    [
        ("GpsSample", "lat", 90.5),
        ("GpsSample", "lon", -180.5),
        ("GpsSample", "heading_deg", 360.0),
        ("GpsSample", "speed_mps", -1.0),
        ("TyreSample", "mu", 1.6),
        ("TyreSample", "confidence", 1.1),
        ("CanSample", "speed_mps", -0.1),
        ("FrictionProfile", "default_mu", -0.1),
        ("Advisory", "warning", "yellow"),
        ("Advisory", "mode", "mpc"),
        ("Advisory", "reason", "Not OK"),
        ("Road", "length_m", 0.0),
        ("SignalState", "stale", "no"),
        ("SpatUpdate", "events", []),
    ],
)
def test_range_and_enum_constraints_are_in_the_schema(
    name: str,
    field: str,
    value: Any,
    schemas: dict[str, dict[str, Any]],
    example_data: dict[str, list[dict[str, Any]]],
) -> None:
    validator = Draft202012Validator(schemas[name])
    bad = copy.deepcopy(example_data[name][-1])
    bad[field] = value
    assert not validator.is_valid(bad)
    with pytest.raises(DecodeError, match=field):  # and the wire refuses it too
        decode(MODELS_BY_NAME[name], json.dumps(bad))


# --- AsyncAPI ------------------------------------------------------------------------------


def _resolve(doc: dict[str, Any], ref: str) -> Any:
    assert ref.startswith("#/"), ref
    node: Any = doc
    for part in ref[2:].split("/"):
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


def _refs(node: Any) -> list[str]:
    if isinstance(node, dict):
        own = [node["$ref"]] if isinstance(node.get("$ref"), str) else []
        return own + [r for v in node.values() for r in _refs(v)]
    if isinstance(node, list):
        return [r for v in node for r in _refs(v)]
    return []


def test_asyncapi_header(asyncapi: dict[str, Any]) -> None:
    assert asyncapi["asyncapi"] == "3.0.0"
    assert asyncapi["info"]["title"] and asyncapi["info"]["version"]
    assert asyncapi["defaultContentType"] == "application/json"
    assert all(s["protocol"] == "zenoh" for s in asyncapi["servers"].values())


def test_every_ref_resolves(asyncapi: dict[str, Any], out_dir: Path) -> None:
    refs = _refs(asyncapi)
    assert refs
    for ref in refs:
        if ref.startswith("#/"):
            _resolve(asyncapi, ref)
        else:  # a schema file beside the document
            assert (out_dir / ref).is_file(), ref


@pytest.mark.parametrize("pattern", keys.ALL_PATTERNS, ids=lambda p: p.name)
def test_a_channel_per_key_pattern(pattern: keys.KeyPattern, asyncapi: dict[str, Any]) -> None:
    channels = [c for c in asyncapi["channels"].values() if c["address"] == pattern.template]
    assert len(channels) == 1, pattern.template
    channel = channels[0]
    assert set(channel.get("parameters", {})) == set(pattern.placeholders)
    messages = channel.get("messages", {})
    if pattern.payload is None:
        assert messages == {}
        return
    assert len(messages) == 1
    message = _resolve(asyncapi, next(iter(messages.values()))["$ref"])
    assert message["contentType"] == encoding_for(MODELS_BY_NAME[pattern.payload])
    payload_ref = message["payload"]["$ref"]
    assert pattern.payload in payload_ref


@pytest.mark.parametrize("pattern", keys.ALL_PATTERNS, ids=lambda p: p.name)
def test_payload_reference_is_the_models_schema(
    pattern: keys.KeyPattern, asyncapi: dict[str, Any], out_dir: Path
) -> None:
    if pattern.payload is None:
        return
    [channel] = [c for c in asyncapi["channels"].values() if c["address"] == pattern.template]
    message = _resolve(asyncapi, next(iter(channel["messages"].values()))["$ref"])
    schema = json.loads((out_dir / message["payload"]["$ref"]).read_text(encoding="utf-8"))
    assert schema["title"] == pattern.payload


@pytest.mark.parametrize("pattern", keys.ALL_PATTERNS, ids=lambda p: p.name)
def test_send_and_receive_operations(pattern: keys.KeyPattern, asyncapi: dict[str, Any]) -> None:
    [(channel_id, channel)] = [
        (cid, c) for cid, c in asyncapi["channels"].items() if c["address"] == pattern.template
    ]
    ops = [
        op
        for op in asyncapi["operations"].values()
        if _resolve(asyncapi, op["channel"]["$ref"]) is channel
    ]
    senders = {op["x-role"] for op in ops if op["action"] == "send"}
    receivers = {op["x-role"] for op in ops if op["action"] == "receive"}
    assert senders == set(pattern.writers)
    assert receivers == set(pattern.readers)
    assert {op["action"] for op in ops} <= {"send", "receive"}
    for op in ops:
        assert op["channel"]["$ref"] == f"#/channels/{channel_id}"
        for ref in op.get("messages", []):
            # AsyncAPI 3: an operation's messages are a subset of its channel's messages.
            assert ref["$ref"].startswith(f"#/channels/{channel_id}/messages/")
            assert _resolve(asyncapi, ref["$ref"]) in channel["messages"].values()
        assert ("messages" in op) == (pattern.payload is not None)


def test_operation_ids_are_unique_and_cover_only_known_channels(asyncapi: dict[str, Any]) -> None:
    ids = list(asyncapi["operations"])
    assert len(ids) == len(set(ids))
    expected = sum(len(p.writers) + len(p.readers) for p in keys.ALL_PATTERNS)
    assert len(ids) == expected
    assert len(asyncapi["channels"]) == len(keys.ALL_PATTERNS)


def test_components_list_every_payload_model(asyncapi: dict[str, Any]) -> None:
    assert set(asyncapi["components"]["messages"]) == set(MODEL_NAMES)
