"""Hypothesis fuzzing of `codec.decode`: junk only ever raises `DecodeError`; valid models
round-trip encode -> decode equal (and validate against their own JSON Schema)."""

import copy
import json
from functools import cache
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from jsonschema import Draft202012Validator

from services.contract import MODELS_BY_NAME, PAYLOAD_MODELS, DecodeError, Reason, decode, encode
from services.contract.asyncapi import json_schema
from services.contract.models import Contract

FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
MODEL_NAMES = sorted(MODELS_BY_NAME)


@cache
def _schema_validator(name: str) -> Draft202012Validator:
    return Draft202012Validator(json_schema(MODELS_BY_NAME[name]))


# --- junk -----------------------------------------------------------------------------------

json_scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats()
    | st.text(max_size=20)
    | st.sampled_from(["", "ego", "TL1", "green", "red", "nmpc", "ok", "1e999", "NaN"])
)
json_values = st.recursive(
    json_scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4)
    ),
    max_leaves=25,
)


def _decode_or_decode_error(
    model: type[Contract], payload: bytes | str, encoding: str | None
) -> None:
    """Decode; a DecodeError is fine, any other exception fails the test. What is accepted
    must be a `model` that re-encodes to an equal message."""
    try:
        message = decode(model, payload, encoding)
    except DecodeError as exc:
        assert exc.reason in {"bad-encoding", "bad-json", "invalid"}
        assert str(exc)
        return
    assert isinstance(message, model)
    again, enc = encode(message)
    assert decode(model, again, enc) == message
    # Nothing the published JSON Schema refuses gets in (no lax coercion of "5" or true).
    _schema_validator(model.__name__).validate(json.loads(payload))


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(value=json_values)
def test_random_json_values(name: str, value: Any) -> None:
    _decode_or_decode_error(MODELS_BY_NAME[name], json.dumps(value).encode(), "application/json")


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(payload=st.binary(max_size=200))
def test_random_bytes(name: str, payload: bytes) -> None:
    _decode_or_decode_error(MODELS_BY_NAME[name], payload, None)


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(
    payload=st.text(max_size=60)
    | st.builds(
        lambda a, s, b: a + s + b,
        st.text(max_size=20),
        st.characters(categories=["Cs"]),
        st.text(max_size=20),
    )
)
def test_random_text_including_lone_surrogates(name: str, payload: str) -> None:
    _decode_or_decode_error(MODELS_BY_NAME[name], payload, "zenoh/string")


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(data=st.data())
def test_right_keys_wrong_values(name: str, data: st.DataObject) -> None:
    model = MODELS_BY_NAME[name]
    fields = list(model.model_fields)
    chosen = data.draw(st.lists(st.sampled_from(fields), unique=True, min_size=1))
    junk = {field: data.draw(json_values, label=field) for field in chosen}
    _decode_or_decode_error(model, json.dumps(junk), "application/json;" + f"tla.{name}.v1")


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(value, dict):
        for key, sub in value.items():
            out += _paths(sub, (*prefix, key))
    elif isinstance(value, list):
        for k, sub in enumerate(value):
            out += _paths(sub, (*prefix, k))
    return out


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(data=st.data())
def test_valid_examples_with_one_value_replaced_by_junk(
    name: str, data: st.DataObject, example_data: dict[str, list[dict[str, Any]]]
) -> None:
    """Deep junk: one value anywhere in a valid payload replaced by a random JSON value."""
    example = copy.deepcopy(data.draw(st.sampled_from(example_data[name])))
    path = data.draw(st.sampled_from(_paths(example)))
    target: Any = example
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = data.draw(json_values)
    _decode_or_decode_error(MODELS_BY_NAME[name], json.dumps(example).encode(), None)


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(
    encoding=st.none()
    | st.text(max_size=40)
    | st.sampled_from(["application/json;", "zenoh/bytes;x"])
)
def test_random_encodings(
    name: str, encoding: str | None, examples: dict[str, list[Contract]]
) -> None:
    payload, _ = encode(examples[name][-1])
    _decode_or_decode_error(MODELS_BY_NAME[name], payload, encoding)


# --- valid models ---------------------------------------------------------------------------

ids = st.from_regex(r"\A[A-Za-z0-9_-]{1,16}\Z")
times = st.floats(min_value=-1e10, max_value=1e10)
small = st.floats(min_value=0.0, max_value=1e3)
metres = st.floats(min_value=0.0, max_value=1e6)
speeds = st.floats(min_value=0.0, max_value=100.0)
mus = st.floats(min_value=0.0, max_value=1.5)
confidences = st.floats(min_value=0.0, max_value=1.0)
lats = st.floats(min_value=-90.0, max_value=90.0)
lons = st.floats(min_value=-180.0, max_value=180.0)
finite = st.floats(allow_nan=False, allow_infinity=False)
texts = st.text(max_size=40)


def opt(strategy: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    return st.none() | strategy


@st.composite
def events(draw: st.DrawFn, min_size: int = 1) -> list[dict[str, Any]]:
    """Events in time order: each starts when (or after) the previous one surely ended."""
    n = draw(st.integers(min_value=min_size, max_value=5))
    t = draw(times)
    out: list[dict[str, Any]] = []
    for k in range(n):
        start = t + draw(small)
        min_end = start + draw(small)
        max_end = min_end + draw(small)
        event: dict[str, Any] = {
            "state": draw(st.sampled_from(["green", "yellow", "red", "dark", "unknown"])),
            "start": draw(opt(st.just(start))),
            "min_end": min_end,
        }
        if draw(st.booleans()):
            event["max_end"] = max_end
            if draw(st.booleans()):
                event["likely_end"] = min(
                    min_end + draw(confidences) * (max_end - min_end), max_end
                )
                event["confidence"] = draw(opt(confidences))
        if k == n - 1 and draw(st.booleans()):
            event["min_end"] = None
            event.pop("likely_end", None)
            if "max_end" in event:
                event["max_end"] = draw(opt(st.just(max_end)))
        out.append(event)
        t = max_end
    return out


@st.composite
def plans(draw: st.DrawFn) -> dict[str, Any]:
    phases = draw(
        st.lists(
            st.fixed_dictionaries(
                {
                    "state": st.sampled_from(["green", "yellow", "red"]),
                    "duration_s": st.floats(min_value=0.1, max_value=120.0),
                }
            ),
            min_size=1,
            max_size=5,
        )
    )
    return {
        "cycle_s": sum(p["duration_s"] for p in phases),
        "offset_s": draw(times),
        "phases": phases,
    }


@st.composite
def roads(draw: st.DrawFn) -> dict[str, Any]:
    length = draw(st.floats(min_value=1.0, max_value=1e5))
    n_seg = draw(st.integers(min_value=1, max_value=3))
    bounds = [length * k / n_seg for k in range(n_seg)] + [length]
    signal_ids = draw(st.lists(ids, unique=True, max_size=4))
    return {
        "road_id": draw(ids),
        "length_m": length,
        "origin": {"lat": draw(lats), "lon": draw(lons)},
        "polyline": draw(st.lists(st.tuples(lats, lons), min_size=2, max_size=5)),
        "speed_limit": [
            {"from_m": bounds[k], "to_m": bounds[k + 1], "limit_mps": draw(speeds)}
            for k in range(n_seg)
        ],
        "min_speed_mps": draw(speeds),
        "signals": [
            {"signal_id": sid, "s_m": draw(st.floats(min_value=0.0, max_value=length))}
            for sid in signal_ids
        ],
    }


@st.composite
def sorted_pair(draw: st.DrawFn, values: st.SearchStrategy[float]) -> list[float]:
    return sorted([draw(values), draw(values)])


@st.composite
def profiles(draw: st.DrawFn) -> dict[str, Any]:
    n = draw(st.integers(min_value=0, max_value=6))
    return {
        "dt_s": draw(st.floats(min_value=0.01, max_value=5.0)),
        "v_mps": draw(st.lists(speeds, min_size=n, max_size=n)),
        "a_mps2": draw(st.lists(st.floats(min_value=-10, max_value=10), min_size=n, max_size=n)),
    }


VALID: dict[str, st.SearchStrategy[dict[str, Any]]] = {
    "SpatUpdate": st.fixed_dictionaries(
        {"signal_id": ids, "timestamp": times, "events": events()},
        optional={"plan": opt(plans()), "source": opt(st.text(max_size=200))},
    ),
    "SpeedLimitUpdate": st.fixed_dictionaries(
        {
            "road_id": ids,
            "timestamp": times,
            "zones": st.lists(
                st.builds(
                    lambda a, d, v, u: {"from_m": a, "to_m": a + d, "limit_mps": v, "until": u},
                    metres,
                    st.floats(min_value=1.0, max_value=1e4),
                    speeds,
                    opt(times),
                ),
                max_size=4,
            ),
        }
    ),
    "SignalState": st.fixed_dictionaries(
        {
            "signal_id": ids,
            "road_id": ids,
            "s_m": metres,
            "timestamp": opt(times),
            "received_at": opt(times),
            "stale": st.booleans(),
        },
        optional={"events": events(min_size=0), "plan": opt(plans()), "source": opt(texts)},
    ),
    "Road": roads(),
    "FrictionProfile": st.fixed_dictionaries(
        {
            "road_id": ids,
            "cell_m": st.floats(min_value=0.1, max_value=100.0),
            "default_mu": mus,
            "cells": st.lists(
                st.fixed_dictionaries(
                    {"from_m": metres, "mu": mus, "confidence": confidences, "updated_at": times}
                ),
                max_size=5,
            ),
        }
    ),
    "CanSample": st.fixed_dictionaries(
        {"vehicle_id": ids, "timestamp": times, "speed_mps": speeds},
        optional={
            "accel_mps2": opt(finite),
            "motor_torque_nm": opt(finite),
            "motor_speed_radps": opt(finite),
        },
    ),
    "GpsSample": st.fixed_dictionaries(
        {
            "vehicle_id": ids,
            "timestamp": times,
            "lat": lats,
            "lon": lons,
            "heading_deg": st.floats(min_value=0.0, max_value=360.0, exclude_max=True),
        },
        optional={"speed_mps": opt(speeds), "hdop": opt(st.floats(min_value=0.0, max_value=50))},
    ),
    "TyreSample": st.fixed_dictionaries(
        {
            "vehicle_id": ids,
            "timestamp": times,
            "lat": lats,
            "lon": lons,
            "mu": mus,
            "confidence": confidences,
        }
    ),
    "Advisory": st.fixed_dictionaries(
        {
            "vehicle_id": ids,
            "timestamp": times,
            "sample_timestamp": times,
            "warning": st.sampled_from(["green", "red", "none"]),
            "reason": st.sampled_from([r.value for r in Reason])
            | st.from_regex(r"\A[a-z0-9-]{1,40}\Z"),
            "mode": st.sampled_from(["mtla", "nmpc"]),
            "compute_ms": small,
        },
        optional={
            "road_id": opt(ids),
            "s_m": opt(finite),
            "v_ref_mps": opt(speeds),
            "a_ref_mps2": opt(finite),
            "v_adm_mps": opt(sorted_pair(speeds)),
            "targets": st.lists(
                st.fixed_dictionaries(
                    {
                        "signal_id": ids,
                        "s_m": metres,
                        "green_index": st.integers(min_value=1, max_value=5),
                        "window": sorted_pair(times),
                    }
                ),
                max_size=4,
            ),
            "n_green": opt(st.integers(min_value=0, max_value=10)),
            "profile": opt(profiles()),
        },
    ),
    "ServiceStats": st.fixed_dictionaries(
        {
            "service": ids,
            "instance": ids,
            "timestamp": times,
            "accepted": st.dictionaries(texts, st.integers(min_value=0), max_size=4),
            "rejected": st.dictionaries(
                texts, st.dictionaries(texts, st.integers(min_value=0), max_size=3), max_size=4
            ),
        }
    ),
}


def test_every_model_has_a_valid_strategy() -> None:
    assert set(VALID) == {m.__name__ for m in PAYLOAD_MODELS}


@pytest.mark.parametrize("name", MODEL_NAMES)
@FUZZ
@given(data=st.data())
def test_valid_models_round_trip_and_fit_their_schema(name: str, data: st.DataObject) -> None:
    model = MODELS_BY_NAME[name]
    message = model.model_validate(data.draw(VALID[name]))
    payload, encoding = encode(message)
    assert decode(model, payload, encoding) == message
    assert decode(model, payload, "application/json") == message
    assert decode(model, payload.decode("utf-8")) == message
    _schema_validator(name).validate(json.loads(payload))
