"""Payload models: every model with valid data, and with invalid data that must raise
`pydantic.ValidationError` naming the offending field."""

import copy
import json
import math
from typing import Any

import pytest
from pydantic import ValidationError

from services.contract import (
    MODELS_BY_NAME,
    PAYLOAD_MODELS,
    FixedTimePlan,
    FrictionProfile,
    GpsSample,
    MovementEvent,
    Reason,
    Road,
    SpatUpdate,
)
from services.contract.models import Contract

DELETE = object()
"""Marks a field to remove from the example instead of replacing it."""

Path = tuple[str | int, ...]


def _with(data: dict[str, Any], path: Path, value: Any) -> dict[str, Any]:
    out = copy.deepcopy(data)
    target: Any = out
    for part in path[:-1]:
        target = target[part]
    if value is DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return out


def _names_field(exc: ValidationError, token: str) -> bool:
    """Whether some error of `exc` names `token`, in its location or in its message."""
    for err in exc.errors():
        where = ".".join(str(p) for p in err["loc"])
        if token in where or token in err["msg"]:
            return True
    return False


NAN, INF = float("nan"), float("inf")

# (model, example index, path, bad value, what the error must name)
INVALID: list[tuple[str, int, Path, Any, str]] = [
    # SpatUpdate
    ("SpatUpdate", 1, ("signal_id",), "", "signal_id"),
    ("SpatUpdate", 1, ("signal_id",), "TL 1", "signal_id"),
    ("SpatUpdate", 1, ("signal_id",), "TL/1", "signal_id"),
    ("SpatUpdate", 1, ("signal_id",), "TL*", "signal_id"),
    ("SpatUpdate", 1, ("signal_id",), 7, "signal_id"),
    ("SpatUpdate", 1, ("signal_id",), DELETE, "signal_id"),
    ("SpatUpdate", 1, ("timestamp",), NAN, "timestamp"),
    ("SpatUpdate", 1, ("timestamp",), INF, "timestamp"),
    ("SpatUpdate", 1, ("timestamp",), -INF, "timestamp"),
    ("SpatUpdate", 1, ("timestamp",), "soon", "timestamp"),
    ("SpatUpdate", 1, ("events",), [], "events"),
    ("SpatUpdate", 1, ("events",), DELETE, "events"),
    ("SpatUpdate", 1, ("events", 0, "state"), "blue", "events.0.state"),
    ("SpatUpdate", 1, ("events", 0, "min_end"), DELETE, "events.0.min_end"),
    ("SpatUpdate", 1, ("events", 0, "start"), NAN, "events.0.start"),
    ("SpatUpdate", 1, ("events", 0, "min_end"), INF, "events.0.min_end"),
    ("SpatUpdate", 1, ("events", 1, "confidence"), 1.01, "events.1.confidence"),
    ("SpatUpdate", 1, ("events", 1, "confidence"), -0.1, "events.1.confidence"),
    # ends before starts, within one event
    ("SpatUpdate", 1, ("events", 0, "min_end"), 1_699_999_980.0, "min_end"),
    ("SpatUpdate", 1, ("events", 2, "min_end"), 1_700_000_044.0, "min_end"),
    ("SpatUpdate", 1, ("events", 1, "max_end"), 1_700_000_030.0, "max_end"),
    ("SpatUpdate", 1, ("events", 1, "likely_end"), 1_700_000_039.0, "likely_end"),
    ("SpatUpdate", 1, ("events", 1, "likely_end"), 1_700_000_046.0, "likely_end"),
    # events out of order
    ("SpatUpdate", 1, ("events", 1, "start"), 1_700_000_004.0, "events[1]"),
    ("SpatUpdate", 1, ("events", 1, "start"), 1_699_999_980.0, "events[1]"),
    ("SpatUpdate", 1, ("events", 2, "min_end"), 1_700_000_042.0, "events"),
    # the plan
    ("SpatUpdate", 1, ("plan", "cycle_s"), 70.0, "cycle_s"),
    ("SpatUpdate", 1, ("plan", "cycle_s"), 0.0, "plan.cycle_s"),
    ("SpatUpdate", 1, ("plan", "cycle_s"), -75.0, "plan.cycle_s"),
    ("SpatUpdate", 1, ("plan", "offset_s"), NAN, "plan.offset_s"),
    ("SpatUpdate", 1, ("plan", "phases"), [], "plan.phases"),
    ("SpatUpdate", 1, ("plan", "phases", 0, "duration_s"), 0.0, "plan.phases.0.duration_s"),
    ("SpatUpdate", 1, ("plan", "phases", 0, "duration_s"), 30.0, "phases sum"),
    ("SpatUpdate", 1, ("plan", "phases", 1, "state"), "dark", "plan.phases.1.state"),
    ("SpatUpdate", 1, ("source",), "x" * 201, "source"),
    # SpeedLimitUpdate
    ("SpeedLimitUpdate", 1, ("road_id",), "road 1", "road_id"),
    ("SpeedLimitUpdate", 1, ("road_id",), "road@1", "road_id"),
    ("SpeedLimitUpdate", 1, ("timestamp",), NAN, "timestamp"),
    ("SpeedLimitUpdate", 1, ("zones",), DELETE, "zones"),
    ("SpeedLimitUpdate", 1, ("zones", 0, "limit_mps"), -1.0, "zones.0.limit_mps"),
    ("SpeedLimitUpdate", 1, ("zones", 0, "limit_mps"), INF, "zones.0.limit_mps"),
    ("SpeedLimitUpdate", 1, ("zones", 0, "from_m"), -5.0, "zones.0.from_m"),
    ("SpeedLimitUpdate", 1, ("zones", 0, "to_m"), 100.0, "to_m"),
    ("SpeedLimitUpdate", 1, ("zones", 0, "to_m"), 50.0, "to_m"),
    ("SpeedLimitUpdate", 1, ("zones", 0, "until"), NAN, "zones.0.until"),
    # SignalState
    ("SignalState", 1, ("signal_id",), "#1", "signal_id"),
    ("SignalState", 1, ("road_id",), "", "road_id"),
    ("SignalState", 1, ("s_m",), -1.0, "s_m"),
    ("SignalState", 1, ("s_m",), NAN, "s_m"),
    ("SignalState", 1, ("stale",), DELETE, "stale"),
    ("SignalState", 1, ("stale",), "maybe", "stale"),
    ("SignalState", 1, ("timestamp",), DELETE, "timestamp"),
    ("SignalState", 1, ("received_at",), INF, "received_at"),
    ("SignalState", 1, ("events", 2, "start"), 1_700_000_040.0, "events[2]"),
    ("SignalState", 1, ("plan", "phases", 1, "duration_s"), 45.0, "phases sum"),
    # Road
    ("Road", 1, ("road_id",), "ring road", "road_id"),
    ("Road", 1, ("length_m",), 0.0, "length_m"),
    ("Road", 1, ("length_m",), -800.0, "length_m"),
    ("Road", 1, ("length_m",), INF, "length_m"),
    ("Road", 1, ("origin", "lat"), 90.5, "origin.lat"),
    ("Road", 1, ("origin", "lat"), -91.0, "origin.lat"),
    ("Road", 1, ("origin", "lon"), 180.01, "origin.lon"),
    ("Road", 1, ("origin", "lon"), NAN, "origin.lon"),
    ("Road", 1, ("polyline", 1), [95.0, 151.2], "polyline.1.0"),
    ("Road", 1, ("polyline", 2), [-33.897, -200.0], "polyline.2.1"),
    ("Road", 1, ("polyline", 2), [-33.897], "polyline.2"),
    ("Road", 1, ("polyline",), [[-33.9, 151.2]], "polyline"),
    ("Road", 1, ("speed_limit",), [], "speed_limit"),
    ("Road", 1, ("speed_limit", 0, "limit_mps"), -13.89, "speed_limit.0.limit_mps"),
    ("Road", 1, ("speed_limit", 1, "to_m"), 900.0, "speed_limit[1]"),
    ("Road", 1, ("speed_limit", 0, "to_m"), 0.0, "to_m"),
    ("Road", 1, ("min_speed_mps",), -0.5, "min_speed_mps"),
    ("Road", 1, ("signals", 0, "s_m"), -1.0, "signals.0.s_m"),
    ("Road", 1, ("signals", 0, "s_m"), 801.0, "signals[0]"),
    ("Road", 1, ("signals", 1, "signal_id"), "A", "duplicate signal_id"),
    ("Road", 1, ("signals", 1, "signal_id"), "B?", "signals.1.signal_id"),
    # FrictionProfile
    ("FrictionProfile", 1, ("road_id",), "a$", "road_id"),
    ("FrictionProfile", 1, ("cell_m",), 0.0, "cell_m"),
    ("FrictionProfile", 1, ("cell_m",), -10.0, "cell_m"),
    ("FrictionProfile", 1, ("default_mu",), 1.51, "default_mu"),
    ("FrictionProfile", 1, ("default_mu",), -0.01, "default_mu"),
    ("FrictionProfile", 1, ("cells", 0, "mu"), 1.6, "cells.0.mu"),
    ("FrictionProfile", 1, ("cells", 0, "mu"), -0.1, "cells.0.mu"),
    ("FrictionProfile", 1, ("cells", 0, "mu"), NAN, "cells.0.mu"),
    ("FrictionProfile", 1, ("cells", 1, "confidence"), 1.5, "cells.1.confidence"),
    ("FrictionProfile", 1, ("cells", 2, "from_m"), -10.0, "cells.2.from_m"),
    ("FrictionProfile", 1, ("cells", 2, "updated_at"), INF, "cells.2.updated_at"),
    # CanSample
    ("CanSample", 1, ("vehicle_id",), "", "vehicle_id"),
    ("CanSample", 1, ("vehicle_id",), "e go", "vehicle_id"),
    ("CanSample", 1, ("speed_mps",), -0.1, "speed_mps"),
    ("CanSample", 1, ("speed_mps",), NAN, "speed_mps"),
    ("CanSample", 1, ("speed_mps",), DELETE, "speed_mps"),
    ("CanSample", 1, ("timestamp",), INF, "timestamp"),
    ("CanSample", 1, ("accel_mps2",), NAN, "accel_mps2"),
    ("CanSample", 1, ("motor_torque_nm",), INF, "motor_torque_nm"),
    ("CanSample", 1, ("motor_speed_radps",), -INF, "motor_speed_radps"),
    # GpsSample
    ("GpsSample", 1, ("vehicle_id",), "v/2", "vehicle_id"),
    ("GpsSample", 1, ("lat",), 90.0001, "lat"),
    ("GpsSample", 1, ("lat",), -90.0001, "lat"),
    ("GpsSample", 1, ("lat",), NAN, "lat"),
    ("GpsSample", 1, ("lon",), 180.0001, "lon"),
    ("GpsSample", 1, ("lon",), -181.0, "lon"),
    ("GpsSample", 1, ("lon",), INF, "lon"),
    ("GpsSample", 1, ("heading_deg",), 360.0, "heading_deg"),
    ("GpsSample", 1, ("heading_deg",), -1.0, "heading_deg"),
    ("GpsSample", 1, ("heading_deg",), NAN, "heading_deg"),
    ("GpsSample", 1, ("speed_mps",), -3.0, "speed_mps"),
    ("GpsSample", 1, ("hdop",), -0.1, "hdop"),
    ("GpsSample", 1, ("timestamp",), DELETE, "timestamp"),
    # TyreSample
    ("TyreSample", 1, ("vehicle_id",), "ego?", "vehicle_id"),
    ("TyreSample", 1, ("mu",), 1.5001, "mu"),
    ("TyreSample", 1, ("mu",), -0.0001, "mu"),
    ("TyreSample", 1, ("mu",), NAN, "mu"),
    ("TyreSample", 1, ("mu",), DELETE, "mu"),
    ("TyreSample", 1, ("confidence",), 1.2, "confidence"),
    ("TyreSample", 1, ("confidence",), -0.2, "confidence"),
    ("TyreSample", 1, ("lat",), 100.0, "lat"),
    ("TyreSample", 1, ("lon",), -180.5, "lon"),
    # Advisory
    ("Advisory", 1, ("vehicle_id",), "*", "vehicle_id"),
    ("Advisory", 1, ("warning",), "yellow", "warning"),
    ("Advisory", 1, ("reason",), "Not OK", "reason"),
    ("Advisory", 1, ("reason",), "", "reason"),
    ("Advisory", 1, ("mode",), "mpc", "mode"),
    ("Advisory", 1, ("road_id",), "a b", "road_id"),
    ("Advisory", 1, ("timestamp",), NAN, "timestamp"),
    ("Advisory", 1, ("sample_timestamp",), DELETE, "sample_timestamp"),
    ("Advisory", 1, ("s_m",), INF, "s_m"),
    ("Advisory", 1, ("v_ref_mps",), -1.0, "v_ref_mps"),
    ("Advisory", 1, ("a_ref_mps2",), NAN, "a_ref_mps2"),
    ("Advisory", 1, ("v_adm_mps",), [10.2, 5.56], "v_adm_mps"),
    ("Advisory", 1, ("v_adm_mps",), [-1.0, 5.56], "v_adm_mps.0"),
    ("Advisory", 1, ("v_adm_mps",), [5.0], "v_adm_mps"),
    ("Advisory", 1, ("targets", 0, "window"), [1_700_000_040.0, 1_700_000_008.0], "window"),
    ("Advisory", 1, ("targets", 0, "window", 1), INF, "targets.0.window.1"),
    ("Advisory", 1, ("targets", 0, "green_index"), 0, "targets.0.green_index"),
    ("Advisory", 1, ("targets", 0, "green_index"), 1.5, "targets.0.green_index"),
    ("Advisory", 1, ("targets", 1, "s_m"), -3.0, "targets.1.s_m"),
    ("Advisory", 1, ("targets", 1, "signal_id"), "TL 3", "targets.1.signal_id"),
    ("Advisory", 1, ("n_green",), -1, "n_green"),
    ("Advisory", 1, ("profile", "dt_s"), 0.0, "profile.dt_s"),
    ("Advisory", 1, ("profile", "v_mps", 1), -0.2, "profile.v_mps.1"),
    ("Advisory", 1, ("profile", "v_mps", 1), NAN, "profile.v_mps.1"),
    ("Advisory", 1, ("profile", "a_mps2", 0), INF, "profile.a_mps2.0"),
    ("Advisory", 1, ("profile", "a_mps2"), [0.0], "a_mps2"),
    ("Advisory", 1, ("compute_ms",), -0.5, "compute_ms"),
    ("Advisory", 1, ("compute_ms",), DELETE, "compute_ms"),
    # ServiceStats
    ("ServiceStats", 1, ("service",), "active map", "service"),
    ("ServiceStats", 1, ("instance",), "", "instance"),
    ("ServiceStats", 1, ("timestamp",), NAN, "timestamp"),
    ("ServiceStats", 1, ("accepted",), {"spat-ingest": "many"}, "accepted.spat-ingest"),
    ("ServiceStats", 1, ("rejected",), {"spat-ingest": 3}, "rejected.spat-ingest"),
]


def test_invalid_cases_cover_every_model() -> None:
    assert {case[0] for case in INVALID} == {m.__name__ for m in PAYLOAD_MODELS}


@pytest.mark.parametrize("name", sorted(MODELS_BY_NAME))
def test_valid_examples_validate(name: str, example_data: dict[str, list[dict[str, Any]]]) -> None:
    model = MODELS_BY_NAME[name]
    for data in example_data[name]:
        message = model.model_validate(data)
        assert model.model_validate(message.model_dump()) == message
        assert model.model_validate_json(message.model_dump_json()) == message


@pytest.mark.parametrize(
    "case", INVALID, ids=[f"{c[0]}-{'.'.join(map(str, c[2]))}={c[3]!r}"[:90] for c in INVALID]
)
def test_invalid_data_raises_naming_the_field(
    case: tuple[str, int, Path, Any, str], example_data: dict[str, list[dict[str, Any]]]
) -> None:
    name, index, path, value, token = case
    model = MODELS_BY_NAME[name]
    bad = _with(example_data[name][index], path, value)
    with pytest.raises(ValidationError) as err:
        model.model_validate(bad)
    assert _names_field(err.value, token), f"{token!r} not named in: {err.value}"
    # The same data as JSON (where JSON can carry it) is refused the same way.
    if not any(isinstance(v, float) and not math.isfinite(v) for v in _leaves(bad)):
        with pytest.raises(ValidationError) as err_json:
            model.model_validate_json(json.dumps(bad))
        assert _names_field(err_json.value, token)


def _leaves(data: Any) -> list[Any]:
    if isinstance(data, dict):
        return [leaf for v in data.values() for leaf in _leaves(v)]
    if isinstance(data, list | tuple):
        return [leaf for v in data for leaf in _leaves(v)]
    return [data]


@pytest.mark.parametrize("name", sorted(MODELS_BY_NAME))
def test_models_are_frozen_and_ignore_unknown_fields(
    name: str, examples: dict[str, list[Contract]], example_data: dict[str, list[dict[str, Any]]]
) -> None:
    model = MODELS_BY_NAME[name]
    newer = dict(example_data[name][0], added_in_v1_1="some value")
    assert model.model_validate(newer) == examples[name][0]
    first_field = next(iter(model.model_fields))
    with pytest.raises(ValidationError):
        setattr(examples[name][0], first_field, None)


def test_boundary_values_are_accepted() -> None:
    for mu in (0.0, 1.5):
        FrictionProfile(road_id="r", cell_m=1.0, default_mu=mu)
    for lat, lon in ((90.0, 180.0), (-90.0, -180.0), (0.0, 0.0)):
        GpsSample(vehicle_id="v", timestamp=0.0, lat=lat, lon=lon, heading_deg=0.0, speed_mps=0.0)
    GpsSample(vehicle_id="v", timestamp=-1.0, lat=0.0, lon=0.0, heading_deg=359.999)
    # An event whose ends equal its start, and equal consecutive bounds, are in order.
    MovementEvent(state="red", start=5.0, min_end=5.0, max_end=5.0, likely_end=5.0)
    SpatUpdate(
        signal_id="s",
        timestamp=0.0,
        events=[
            MovementEvent(state="red", start=0.0, min_end=10.0),
            MovementEvent(state="green", start=10.0, min_end=20.0),
        ],
    )


def test_event_ends_before_start_with_unknown_min_end() -> None:
    """An end before the start is refused whichever end it is, even with min_end unknown."""
    for end in ("max_end", "likely_end"):
        with pytest.raises(ValidationError, match=f"{end} 5.0 is before start 10.0"):
            MovementEvent.model_validate({"state": "red", "start": 10.0, "min_end": None, end: 5})


def test_movement_event_end_prefers_likely_then_min_then_max() -> None:
    assert MovementEvent(state="red", min_end=3.0, max_end=9.0, likely_end=5.0).end == 5.0
    assert MovementEvent(state="red", min_end=3.0, max_end=9.0).end == 3.0
    assert MovementEvent(state="red", min_end=None, max_end=9.0).end == 9.0
    assert MovementEvent(state="red", min_end=None).end is None


def test_fixed_time_plan_tolerates_round_off_in_the_sum() -> None:
    plan = FixedTimePlan(
        cycle_s=0.3,
        offset_s=0.0,
        phases=[{"state": "green", "duration_s": 0.1}, {"state": "red", "duration_s": 0.2}],
    )
    assert sum(p.duration_s for p in plan.phases) != plan.cycle_s  # 0.30000000000000004
    with pytest.raises(ValidationError, match=r"phases sum to 0\.31 s"):
        FixedTimePlan(
            cycle_s=0.3,
            offset_s=0.0,
            phases=[{"state": "green", "duration_s": 0.11}, {"state": "red", "duration_s": 0.2}],
        )


def test_road_limit_at_and_friction_mu_at(examples: dict[str, list[Contract]]) -> None:
    road = examples["Road"][1]
    assert isinstance(road, Road)
    assert road.limit_at(0.0) == 13.89
    assert road.limit_at(299.9) == 13.89
    assert road.limit_at(300.0) == 8.33
    assert road.limit_at(800.0) == 8.33  # the end belongs to the last segment
    assert road.limit_at(5000.0) == 8.33
    assert road.limit_at(-5.0) == 13.89
    profile = examples["FrictionProfile"][1]
    assert isinstance(profile, FrictionProfile)
    assert profile.mu_at(99.9) == 0.9
    assert profile.mu_at(100.0) == 0.3
    assert profile.mu_at(109.99) == 0.3
    assert profile.mu_at(110.0) == 0.0
    assert profile.mu_at(125.0) == 1.5
    assert profile.mu_at(130.0) == 0.9


def test_reason_values_fit_the_advisory_reason_field(
    example_data: dict[str, list[dict[str, Any]]],
) -> None:
    advisory = MODELS_BY_NAME["Advisory"]
    for reason in Reason:
        advisory.model_validate(dict(example_data["Advisory"][0], reason=reason.value))
    assert {r.value for r in Reason} >= {
        "ok",
        "inactive",
        "no-signal-data",
        "stale-spat",
        "no-feasible",
        "off-road",
    }
