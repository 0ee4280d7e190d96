"""What the contract tests check payloads with, and the messages they send.

Payloads received are checked against the published JSON Schemas
(`services.contract.asyncapi.json_schema`, what `tla schema` writes) and their Zenoh encoding
(`application/json;tla.<Model>.v1`), not only by decoding them with the project's models.
"""

import time
from functools import cache
from typing import Any

import jsonschema
import zenoh

from services.contract import (
    CanSample,
    GpsSample,
    MovementEvent,
    Road,
    ServiceStats,
    SpatUpdate,
    encode,
)
from services.contract.asyncapi import json_schema
from services.contract.codec import encoding_for
from services.contract.models import MODELS_BY_NAME, Contract
from services.geometry import RoadGeometry

from .live import Received


@cache
def validator(model_name: str) -> jsonschema.protocols.Validator:
    """A Draft 2020-12 validator of the published schema of `model_name`."""
    schema = json_schema(MODELS_BY_NAME[model_name])
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema, format_checker=cls.FORMAT_CHECKER)


def schema_valid(model_name: str, item: Received) -> dict[str, Any]:
    """The JSON document of `item`, asserted valid against `model_name`'s schema and encoding."""
    assert item.kind == zenoh.SampleKind.PUT, f"{item.key}: {item.kind}"
    expected = encoding_for(MODELS_BY_NAME[model_name])
    assert item.encoding == expected, f"{item.key}: encoding {item.encoding}, not {expected}"
    doc = item.json()
    errors = sorted(validator(model_name).iter_errors(doc), key=lambda e: list(e.path))
    assert not errors, f"{item.key}: not a valid {model_name}: " + "; ".join(
        f"{'/'.join(map(str, e.path))}: {e.message}" for e in errors[:5]
    )
    assert isinstance(doc, dict)
    return doc


def get_all(session: zenoh.Session, selector: str, timeout_s: float = 10.0) -> list[Received]:
    """Every reply of a get, each asserted to be a sample (not an error)."""
    out: list[Received] = []
    for reply in session.get(selector, timeout=timeout_s):
        assert reply.ok is not None, (
            f"get {selector}: error {reply.err.payload.to_string() if reply.err else ''}"
        )
        s = reply.ok
        out.append(Received(str(s.key_expr), s.payload.to_bytes(), str(s.encoding), s.kind))
    return out


def put(session: zenoh.Session, key: str, message: Contract) -> None:
    """Put `message` on `key` with its contract encoding."""
    payload, encoding = encode(message)
    session.put(key, payload, encoding=encoding)


def stats_of(session: zenoh.Session, site: str, service: str) -> ServiceStats:
    """Counters of the instances of `service` on `site`, added up."""
    total = ServiceStats(service=service, instance="all", timestamp=time.time())
    found = False
    for item in get_all(session, f"tla/{site}/stats/{service}/*"):
        stats = ServiceStats.model_validate(schema_valid("ServiceStats", item))
        found = True
        for key, n in stats.accepted.items():
            total.accepted[key] = total.accepted.get(key, 0) + n
        for key, reasons in stats.rejected.items():
            mine = total.rejected.setdefault(key, {})
            for reason, n in reasons.items():
                mine[reason] = mine.get(reason, 0) + n
    assert found, f"no stats of {service} on tla/{site}/stats/{service}/*"
    return total


def rejected(stats: ServiceStats, pattern: str, reason: str) -> int:
    return stats.rejected.get(pattern, {}).get(reason, 0)


def spat(signal_id: str, t: float, state: str = "green", source: str = "contract") -> SpatUpdate:
    """A SpatUpdate at time `t`: `state` for 20 s more, then red (actuated: no plan)."""
    return SpatUpdate(
        signal_id=signal_id,
        timestamp=t,
        events=[
            MovementEvent(state=state, start=t - 1.0, min_end=t + 20.0, max_end=t + 20.0),
            MovementEvent(state="red", start=t + 20.0, min_end=t + 50.0, max_end=t + 50.0),
        ],
        source=source,
    )


def fix(road: Road, vehicle: str, s_m: float, t: float, speed: float = 10.0) -> GpsSample:
    """A GPS fix of `vehicle` on `road` at abscissa `s_m`, heading along it."""
    lat, lon, heading = RoadGeometry.from_road(road).position_at(s_m)
    return GpsSample(
        vehicle_id=vehicle,
        timestamp=t,
        lat=lat,
        lon=lon,
        heading_deg=heading % 360.0,
        speed_mps=speed,
    )


def can(vehicle: str, t: float, speed: float = 10.0) -> CanSample:
    return CanSample(vehicle_id=vehicle, timestamp=t, speed_mps=speed, accel_mps2=0.0)
