"""Export the contract: one JSON Schema per payload model and an AsyncAPI 3.0 document.

Both are generated from `services.contract.models` and `services.contract.keys`, never written
by hand. The AsyncAPI document has one channel per key pattern (its address is the key
expression with `{site}`-style parameters), the payload schema of its messages, and one
operation per writer (`send`) and reader (`receive`).
"""

import json
import re
from pathlib import Path
from typing import Any

import yaml

from services.contract.codec import encoding_for, schema_name
from services.contract.keys import ALL_PATTERNS, KeyPattern
from services.contract.models import MODELS_BY_NAME, PAYLOAD_MODELS, Contract

_PARAM_DESCRIPTIONS = {
    "site": "edge site id (default `demo`)",
    "signal": "signal id",
    "road": "road id",
    "vehicle": "vehicle id",
    "service": "service name (activemap, advisory, hmi, simulator)",
    "instance": "service instance id",
}
_ID_REGEX = "^[A-Za-z0-9_-]{1,128}$"


def json_schema(model: type[Contract]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of one payload model."""
    schema = model.model_json_schema(mode="serialization")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = f"urn:tla-edge:{schema_name(model)}"
    return schema


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def asyncapi_document() -> dict[str, Any]:
    """The AsyncAPI 3.0 document of the key space."""
    channels: dict[str, Any] = {}
    operations: dict[str, Any] = {}
    messages: dict[str, Any] = {}
    for model in PAYLOAD_MODELS:
        messages[model.__name__] = {
            "name": model.__name__,
            "title": model.__name__,
            "contentType": encoding_for(model),
            "summary": (model.__doc__ or "").strip().splitlines()[0],
            "payload": {"$ref": f"schemas/{model.__name__}.schema.json"},
        }
    for pattern in ALL_PATTERNS:
        channels[pattern.name] = _channel(pattern)
        for role, action in [(w, "send") for w in pattern.writers] + [
            (r, "receive") for r in pattern.readers
        ]:
            op_id = f"{_slug(role)}_{action}_{_slug(pattern.name)}"
            op: dict[str, Any] = {
                "action": action,
                "channel": {"$ref": f"#/channels/{pattern.name}"},
                "summary": f"{role} {'puts' if action == 'send' else 'receives'} {pattern.kind}",
                "x-role": role,
            }
            if pattern.payload:
                op["messages"] = [{"$ref": f"#/channels/{pattern.name}/messages/{pattern.payload}"}]
            operations[op_id] = op
    return {
        "asyncapi": "3.0.0",
        "info": {
            "title": "tla-edge key space",
            "version": "1.0.0",
            "description": (
                "Zenoh key space of tla-edge: SPaT ingest, the active map, vehicle samples and "
                "advisories. Payloads are UTF-8 JSON with Zenoh encoding "
                "`application/json;tla.<Model>.v1`."
            ),
        },
        "defaultContentType": "application/json",
        "servers": {
            "edge": {
                "host": "127.0.0.1:7447",
                "protocol": "zenoh",
                "description": "Zenoh router or `tla demo` listen endpoint (tcp/HOST:PORT).",
            }
        },
        "channels": channels,
        "operations": operations,
        "components": {"messages": messages},
    }


def _channel(pattern: KeyPattern) -> dict[str, Any]:
    channel: dict[str, Any] = {
        "address": pattern.template,
        "title": pattern.name,
        "description": f"{pattern.description} Kind: {pattern.kind}.",
        "parameters": {
            p: {"description": _PARAM_DESCRIPTIONS.get(p, p), "x-pattern": _ID_REGEX}
            for p in pattern.placeholders
        },
        "x-writers": list(pattern.writers),
        "x-readers": list(pattern.readers),
    }
    if pattern.payload:
        channel["messages"] = {
            pattern.payload: {"$ref": f"#/components/messages/{pattern.payload}"}
        }
    return channel


def write_contract(out: Path) -> list[Path]:
    """Write `schemas/<Model>.schema.json` for every model and `asyncapi.yaml` under `out`."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "schemas").mkdir(exist_ok=True)
    written = []
    for name, model in MODELS_BY_NAME.items():
        path = out / "schemas" / f"{name}.schema.json"
        path.write_text(json.dumps(json_schema(model), indent=2) + "\n", encoding="utf-8")
        written.append(path)
    doc = out / "asyncapi.yaml"
    doc.write_text(yaml.safe_dump(asyncapi_document(), sort_keys=False), encoding="utf-8")
    written.append(doc)
    return written
