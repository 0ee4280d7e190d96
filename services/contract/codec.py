"""JSON encoding of payloads with the Zenoh encoding `application/json;tla.<Model>.v1`.

`encode` / `decode` know nothing of Zenoh sessions: they turn a model into bytes plus the
encoding string that goes with it, and back. On the way in, the encoding is checked:

- `application/json;tla.<Model>.v1` (what our producers send) must name the expected model;
- `application/json` without a schema, and Zenoh's defaults for an untyped put
  (`zenoh/bytes`, `zenoh/string`, or no encoding at all), are accepted so that a client using
  none of our code can publish plain JSON;
- any other encoding (`text/plain`, `application/cbor`, another model's schema, ...) is refused.

The JSON is validated in pydantic's strict mode, so what is accepted is what the published
JSON Schemas allow: a number is a JSON number (an integer is fine for a float), never a
string or a boolean (`"5"` or `true` for a time are refused, not coerced), a boolean is
`true`/`false`, not `"no"` or `0`.

Every refusal is a `DecodeError` whose `reason` is a short code for counters
(`bad-encoding`, `bad-json`, `invalid`).
"""

from typing import TypeVar

from pydantic import ValidationError

from services.contract.models import Contract

JSON_MIME = "application/json"
SCHEMA_VERSION = "v1"
_UNTYPED = frozenset({"", "zenoh/bytes", "zenoh/string"})

M = TypeVar("M", bound=Contract)


class DecodeError(ValueError):
    """A payload that cannot be accepted; `reason` is a counter label."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def schema_name(model: type[Contract]) -> str:
    """`tla.<Model>.v1`, the schema part of the encoding."""
    return f"tla.{model.__name__}.{SCHEMA_VERSION}"


def encoding_for(model: type[Contract]) -> str:
    """The full encoding string, e.g. `application/json;tla.SpatUpdate.v1`."""
    return f"{JSON_MIME};{schema_name(model)}"


def encode(message: Contract) -> tuple[bytes, str]:
    """The UTF-8 JSON bytes of `message` and its encoding string."""
    return message.model_dump_json(exclude_none=False).encode("utf-8"), encoding_for(type(message))


def check_encoding(model: type[Contract], encoding: str | None) -> None:
    """Raise `DecodeError("bad-encoding")` unless `encoding` is acceptable for `model`."""
    enc = (encoding or "").strip()
    if enc in _UNTYPED:
        return
    mime, _, schema = enc.partition(";")
    if mime != JSON_MIME:
        raise DecodeError("bad-encoding", f"encoding {enc!r} is not {JSON_MIME}")
    if schema and schema != schema_name(model):
        raise DecodeError(
            "bad-encoding", f"schema {schema!r} does not match expected {schema_name(model)!r}"
        )


def decode(
    model: type[M], payload: bytes | bytearray | memoryview | str, encoding: str | None = None
) -> M:
    """Parse and validate `payload` as `model`; raise `DecodeError` on any problem."""
    check_encoding(model, encoding)
    try:
        data = payload.encode("utf-8") if isinstance(payload, str) else bytes(payload)
    except UnicodeEncodeError as exc:  # a str with lone surrogates is not UTF-8 text
        raise DecodeError("bad-json", f"{model.__name__}: payload is not UTF-8: {exc}") from exc
    try:
        return model.model_validate_json(data, strict=True)
    except ValidationError as exc:
        kinds = {e["type"] for e in exc.errors()}
        reason = "bad-json" if kinds & {"json_invalid", "json_type"} else "invalid"
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or model.__name__
        raise DecodeError(reason, f"{model.__name__}.{where}: {first['msg']}") from exc
