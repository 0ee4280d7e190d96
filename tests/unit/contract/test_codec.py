"""Encoding `application/json;tla.<Model>.v1`: what `encode` writes and what `decode` accepts."""

import json

import pytest
import zenoh

from services.contract import (
    MODELS_BY_NAME,
    CanSample,
    DecodeError,
    GpsSample,
    SpatUpdate,
    decode,
    encode,
    encoding_for,
    schema_name,
)
from services.contract.models import Contract

GPS = GpsSample(vehicle_id="ego", timestamp=10.0, lat=45.5, lon=9.15, heading_deg=90.0)


@pytest.mark.parametrize("name", sorted(MODELS_BY_NAME))
def test_encoding_strings(name: str) -> None:
    model = MODELS_BY_NAME[name]
    assert schema_name(model) == f"tla.{name}.v1"
    assert encoding_for(model) == f"application/json;tla.{name}.v1"


@pytest.mark.parametrize("name", sorted(MODELS_BY_NAME))
def test_encoding_strings_are_zenohs_own_spelling(name: str) -> None:
    """What a Zenoh publisher sets (`Encoding.APPLICATION_JSON.with_schema`) is what we write,
    and the strings Zenoh reports for untyped or plain-JSON samples are accepted."""
    model = MODELS_BY_NAME[name]
    assert str(zenoh.Encoding.APPLICATION_JSON.with_schema(schema_name(model))) == (
        encoding_for(model)
    )
    assert str(zenoh.Encoding(encoding_for(model))) == encoding_for(model)
    payload, _ = encode(GPS)
    for untyped in (zenoh.Encoding.ZENOH_BYTES, zenoh.Encoding.ZENOH_STRING, zenoh.Encoding("")):
        assert decode(GpsSample, payload, str(untyped)) == GPS
    assert decode(GpsSample, payload, str(zenoh.Encoding.APPLICATION_JSON)) == GPS


@pytest.mark.parametrize("name", sorted(MODELS_BY_NAME))
def test_encode_writes_utf8_json_with_every_field(
    name: str, examples: dict[str, list[Contract]]
) -> None:
    for message in examples[name]:
        payload, encoding = encode(message)
        assert isinstance(payload, bytes)
        assert encoding == f"application/json;tla.{name}.v1"
        data = json.loads(payload.decode("utf-8"))
        assert set(data) == set(type(message).model_fields)  # nulls included
        assert decode(type(message), payload, encoding) == message


def test_encode_keeps_non_ascii_text_as_utf8() -> None:
    spat = SpatUpdate(
        signal_id="TL1",
        timestamp=1.0,
        events=[{"state": "red", "min_end": None}],
        source="contrôleur µ",
    )
    payload, _ = encode(spat)
    assert "contrôleur µ" in payload.decode("utf-8")
    assert decode(SpatUpdate, payload).source == "contrôleur µ"


@pytest.mark.parametrize(
    "encoding",
    [
        "application/json;tla.GpsSample.v1",
        "application/json",
        " application/json ",
        "zenoh/bytes",
        "zenoh/string",
        "",
        None,
    ],
)
def test_accepted_encodings(encoding: str | None) -> None:
    payload, _ = encode(GPS)
    assert decode(GpsSample, payload, encoding) == GPS


@pytest.mark.parametrize(
    "encoding",
    [
        "application/json;tla.CanSample.v1",
        "application/json;tla.GpsSample.v2",
        "application/json;tla.gpssample.v1",
        "application/json;GpsSample",
        "application/json;tla.GpsSample.v1;extra",
        "text/plain",
        "text/plain;tla.GpsSample.v1",
        "text/json",
        "application/cbor",
        "application/jsonx",
        "application/yaml",
        "zenoh/serialized",
        "zenoh/int32",
    ],
)
def test_refused_encodings(encoding: str) -> None:
    payload, _ = encode(GPS)
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, payload, encoding)
    assert err.value.reason == "bad-encoding"
    assert repr(encoding.strip()) in str(err.value) or "schema" in str(err.value)


def test_another_models_payload_is_refused_by_its_encoding() -> None:
    can = CanSample(vehicle_id="ego", timestamp=1.0, speed_mps=3.0)
    payload, encoding = encode(can)
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, payload, encoding)
    assert err.value.reason == "bad-encoding"
    assert "tla.CanSample.v1" in str(err.value) and "tla.GpsSample.v1" in str(err.value)
    # Without the encoding the content itself is checked: it lacks lat, lon and heading.
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, payload)
    assert err.value.reason == "invalid"


@pytest.mark.parametrize(
    "payload",
    [b"", b"{", b"not json", b'{"vehicle_id": "ego",}', b"\xff\xfe\xfa", b"[" * 5000, "{'a': 1}"],
)
def test_bad_json_is_bad_json(payload: bytes | str) -> None:
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, payload, "application/json")
    assert err.value.reason == "bad-json"
    assert str(err.value).startswith("GpsSample")


def test_lone_surrogates_in_a_str_payload_are_bad_json() -> None:
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, '{"vehicle_id": "\ud800"}')
    assert err.value.reason == "bad-json"


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        (b"[]", "GpsSample"),
        (b"42", "GpsSample"),
        (b"null", "GpsSample"),
        (b'{"vehicle_id": "ego"}', "timestamp"),
        (b'{"vehicle_id":"e go","timestamp":1,"lat":0,"lon":0,"heading_deg":0}', "vehicle_id"),
        (b'{"vehicle_id":"ego","timestamp":NaN,"lat":0,"lon":0,"heading_deg":0}', "timestamp"),
        (b'{"vehicle_id":"ego","timestamp":1,"lat":1e999,"lon":0,"heading_deg":0}', "lat"),
        (b'{"vehicle_id":"ego","timestamp":1,"lat":0,"lon":-Infinity,"heading_deg":0}', "lon"),
        (b'{"vehicle_id":"ego","timestamp":1,"lat":95,"lon":0,"heading_deg":0}', "lat"),
        (
            b'{"vehicle_id":"ego","timestamp":1,"lat":0,"lon":0,"heading_deg":0,"speed_mps":-1}',
            "speed",
        ),
    ],
)
def test_invalid_content_is_invalid_and_names_the_field(payload: bytes, field: str) -> None:
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, payload, "application/json;tla.GpsSample.v1")
    assert err.value.reason == "invalid"
    assert field in str(err.value)
    assert isinstance(err.value, ValueError)


@pytest.mark.parametrize("kind", [bytes, bytearray, memoryview, str])
def test_payload_may_be_any_bytes_like_or_str(kind: type) -> None:
    payload, encoding = encode(GPS)
    given = payload.decode("utf-8") if kind is str else kind(payload)
    assert decode(GpsSample, given, encoding) == GPS


def test_decode_error_carries_the_cause() -> None:
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, b'{"lat": 1}')
    assert err.value.__cause__ is not None


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("timestamp", "5"),
        ("timestamp", True),
        ("lat", "45.5"),
        ("heading_deg", False),
        ("speed_mps", "1.5"),
        ("vehicle_id", 7),
        ("hdop", [1.0]),
    ],
)
def test_wrong_json_types_are_refused_not_coerced(field: str, value: object) -> None:
    """What the JSON Schema calls wrong is refused on the wire: `"5"` or `true` is no time."""
    data = dict(json.loads(encode(GPS)[0]), **{field: value})
    with pytest.raises(DecodeError) as err:
        decode(GpsSample, json.dumps(data), "application/json")
    assert err.value.reason == "invalid"
    assert field in str(err.value)


@pytest.mark.parametrize(("field", "value"), [("stale", "no"), ("stale", 0), ("s_m", "300")])
def test_signal_state_booleans_and_numbers_are_strict(
    field: str, value: object, example_data: dict[str, list[dict[str, object]]]
) -> None:
    data = dict(example_data["SignalState"][0], **{field: value})
    with pytest.raises(DecodeError, match=field):
        decode(MODELS_BY_NAME["SignalState"], json.dumps(data))


def test_integers_are_fine_for_floats() -> None:
    raw = b'{"vehicle_id":"ego","timestamp":10,"lat":45,"lon":9,"heading_deg":90}'
    gps = decode(GpsSample, raw, "application/json")
    assert gps.timestamp == 10.0 and isinstance(gps.timestamp, float)
