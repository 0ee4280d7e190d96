"""Valid example payloads of every contract model, shared by the contract tests.

Each model has a minimal example (optional fields left out) and a full one (every optional
field set), so that schema and codec tests see both the null and the filled form.
"""

from typing import Any

import pytest

from services.contract import MODELS_BY_NAME
from services.contract.models import Contract

T0 = 1_700_000_000.0
"""A UNIX time used as 'now' in the examples, s."""

_PLAN: dict[str, Any] = {
    "cycle_s": 75.0,
    "offset_s": 18.0,
    "phases": [{"state": "green", "duration_s": 35.0}, {"state": "red", "duration_s": 40.0}],
}
_EVENTS: list[dict[str, Any]] = [
    {"state": "red", "start": T0 - 10.0, "min_end": T0 + 5.0, "max_end": T0 + 8.0},
    {
        "state": "green",
        "start": T0 + 8.0,
        "min_end": T0 + 40.0,
        "max_end": T0 + 45.0,
        "likely_end": T0 + 43.0,
        "confidence": 0.8,
    },
    {"state": "yellow", "start": T0 + 45.0, "min_end": T0 + 48.0},
    {"state": "red", "start": T0 + 48.0, "min_end": None},
]

EXAMPLE_DATA: dict[str, list[dict[str, Any]]] = {
    "SpatUpdate": [
        {"signal_id": "TL1", "timestamp": T0, "events": [{"state": "unknown", "min_end": None}]},
        {
            "signal_id": "TL-2_b",
            "timestamp": T0,
            "events": _EVENTS,
            "plan": _PLAN,
            "source": "controller 7",
        },
    ],
    "SpeedLimitUpdate": [
        {"road_id": "corridor", "timestamp": T0, "zones": []},
        {
            "road_id": "corridor",
            "timestamp": T0,
            "zones": [
                {"from_m": 100.0, "to_m": 400.0, "limit_mps": 8.33, "until": T0 + 3600.0},
                {"from_m": 0.0, "to_m": 50.0, "limit_mps": 0.0},
            ],
        },
    ],
    "SignalState": [
        {
            "signal_id": "TL1",
            "road_id": "corridor",
            "s_m": 300.0,
            "timestamp": None,
            "received_at": None,
            "stale": True,
        },
        {
            "signal_id": "TL2",
            "road_id": "corridor",
            "s_m": 650.0,
            "timestamp": T0,
            "received_at": T0 + 0.01,
            "stale": False,
            "events": _EVENTS,
            "plan": _PLAN,
            "source": "fixed-time",
        },
    ],
    "Road": [
        {
            "road_id": "corridor",
            "length_m": 1500.0,
            "origin": {"lat": 45.503, "lon": 9.156},
            "polyline": [[45.503, 9.156], [45.503, 9.1752]],
            "speed_limit": [{"from_m": 0.0, "to_m": 1500.0, "limit_mps": 13.89}],
            "min_speed_mps": 5.56,
        },
        {
            "road_id": "ring-road",
            "length_m": 800.0,
            "origin": {"lat": -33.9, "lon": 151.2},
            "polyline": [[-33.9, 151.2], [-33.897, 151.2], [-33.897, 151.204]],
            "speed_limit": [
                {"from_m": 0.0, "to_m": 300.0, "limit_mps": 13.89},
                {"from_m": 300.0, "to_m": 800.0, "limit_mps": 8.33},
            ],
            "min_speed_mps": 0.0,
            "signals": [{"signal_id": "A", "s_m": 250.0}, {"signal_id": "B", "s_m": 800.0}],
        },
    ],
    "FrictionProfile": [
        {"road_id": "corridor", "cell_m": 10.0, "default_mu": 0.9},
        {
            "road_id": "corridor",
            "cell_m": 10.0,
            "default_mu": 0.9,
            "cells": [
                {"from_m": 100.0, "mu": 0.3, "confidence": 0.7, "updated_at": T0},
                {"from_m": 110.0, "mu": 0.0, "confidence": 0.0, "updated_at": T0},
                {"from_m": 120.0, "mu": 1.5, "confidence": 1.0, "updated_at": T0},
            ],
        },
    ],
    "CanSample": [
        {"vehicle_id": "ego", "timestamp": T0, "speed_mps": 0.0},
        {
            "vehicle_id": "ego",
            "timestamp": T0,
            "speed_mps": 11.1,
            "accel_mps2": -1.5,
            "motor_torque_nm": -80.0,
            "motor_speed_radps": 322.0,
        },
    ],
    "GpsSample": [
        {"vehicle_id": "ego", "timestamp": T0, "lat": 45.503, "lon": 9.156, "heading_deg": 0.0},
        {
            "vehicle_id": "v_2",
            "timestamp": T0,
            "lat": -90.0,
            "lon": 180.0,
            "heading_deg": 359.9,
            "speed_mps": 11.1,
            "hdop": 0.8,
        },
    ],
    "TyreSample": [
        {
            "vehicle_id": "ego",
            "timestamp": T0,
            "lat": 90.0,
            "lon": -180.0,
            "mu": 0.0,
            "confidence": 0.0,
        },
        {
            "vehicle_id": "ego",
            "timestamp": T0,
            "lat": 45.503,
            "lon": 9.16,
            "mu": 1.5,
            "confidence": 1.0,
        },
    ],
    "Advisory": [
        {
            "vehicle_id": "ego",
            "timestamp": T0,
            "sample_timestamp": T0 - 0.02,
            "warning": "none",
            "reason": "off-road",
            "mode": "mtla",
            "compute_ms": 0.0,
        },
        {
            "vehicle_id": "ego",
            "timestamp": T0,
            "sample_timestamp": T0 - 0.02,
            "warning": "red",
            "reason": "ok",
            "mode": "nmpc",
            "road_id": "corridor",
            "s_m": 120.5,
            "v_ref_mps": 9.0,
            "a_ref_mps2": -0.4,
            "v_adm_mps": [5.56, 10.2],
            "targets": [
                {"signal_id": "TL2", "s_m": 650.0, "green_index": 1, "window": [T0 + 8, T0 + 40]},
                {"signal_id": "TL3", "s_m": 1000.0, "green_index": 2, "window": [T0, T0]},
            ],
            "n_green": 2,
            "profile": {"dt_s": 0.5, "v_mps": [9.0, 8.8, 8.6], "a_mps2": [-0.4, -0.4, 0.0]},
            "compute_ms": 12.5,
        },
    ],
    "ServiceStats": [
        {"service": "activemap", "instance": "a1", "timestamp": T0},
        {
            "service": "activemap",
            "instance": "a1",
            "timestamp": T0,
            "accepted": {"spat-ingest": 10},
            "rejected": {"spat-ingest": {"invalid": 3, "older-than-current": 1}},
        },
    ],
}
"""Valid JSON-shaped data per model name: minimal first, then full."""

assert set(EXAMPLE_DATA) == set(MODELS_BY_NAME), "every payload model needs examples"


@pytest.fixture(scope="session")
def example_data() -> dict[str, list[dict[str, Any]]]:
    """Valid JSON-shaped data per model name (minimal first, then full)."""
    return EXAMPLE_DATA


@pytest.fixture(scope="session")
def examples() -> dict[str, list[Contract]]:
    """Validated example models per model name."""
    return {
        name: [MODELS_BY_NAME[name].model_validate(d) for d in data]
        for name, data in EXAMPLE_DATA.items()
    }
