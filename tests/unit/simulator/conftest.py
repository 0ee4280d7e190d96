"""Small scenarios built in code for the simulator's unit tests."""

from collections.abc import Callable
from typing import Any

import pytest

from services.contract.scenario import Scenario, parse_scenario

ScenarioFactory = Callable[..., Scenario]


def one_light(
    phases: list[tuple[str, float]],
    *,
    s_line: float = 150.0,
    offset_s: float = 0.0,
    length_m: float = 400.0,
    v0_kmh: float = 36.0,
    limit_kmh: float = 50.0,
    duration_s: float = 120.0,
    mu: float = 0.9,
    network: dict[str, float] | None = None,
) -> Scenario:
    """A straight road with one fixed-time light and one vehicle entering at 0 m, 0 s."""
    data: dict[str, Any] = {
        "name": "one-light",
        "origin": {"lat": 45.0, "lon": 9.0},
        "road": {
            "id": "r",
            "length_m": length_m,
            "heading_deg": 90.0,
            "speed_limit_kmh": limit_kmh,
            "min_speed_kmh": 10.0,
        },
        "signals": [
            {
                "id": "TL",
                "s_m": s_line,
                "cycle_s": sum(d for _, d in phases),
                "offset_s": offset_s,
                "phases": [{"state": c, "duration_s": d} for c, d in phases],
            }
        ],
        "friction": [{"from_m": 0.0, "to_m": length_m, "mu": mu}],
        "vehicles": [{"id": "ego", "start_s_m": 0.0, "start_time_s": 0.0, "v0_kmh": v0_kmh}],
        "duration_s": duration_s,
        "network": network or {"latency_ms": 10.0, "loss": 0.0},
    }
    return parse_scenario(data)


@pytest.fixture
def make_one_light() -> ScenarioFactory:
    """Factory of one-light scenarios (see `one_light`)."""
    return one_light
