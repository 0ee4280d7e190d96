"""The figures of a run: one summary object per driver (the fields of SCENARIOS.md, plus ours).

Definitions (SCENARIOS.md, and choices where it is silent):
- `travel_time_s`: from entry until the front reaches the road end (None if it does not);
- `stops`: times the speed came below 0.1 m/s after moving (re-armed above 1 m/s);
- `energy_kwh_per_100km`: battery energy (traction, regeneration, auxiliaries) over the distance
  driven by the front; `aec_kwh_per_100km`: the paper's A.E.C. (eq. AEC) at the last sample;
- `red_crossings` / `yellow_crossings`: stop lines the front crossed while red / yellow;
- `speeding_s`: time in steps whose start or end speed exceeded the limit;
- `rms_jerk_mps3`, `max_abs_jerk_mps3`, `max_abs_accel_mps2`: over the trace rows;
- `warnings {green, red}`: warnings issued, i.e. steps where the shown warning became green /
  red (from another value); `warning_time_s` how long each was shown;
- `advisory_compute_ms {p50, p99, max}`: wall time of the edge half per sample (None without
  advice) — the only fields that are not deterministic for a seed.
With several vehicles the driver object aggregates them (sums of counts and times, maxima of
maxima, total energy over total distance, mean A.E.C., mean travel time if all arrived) and
lists each vehicle under `vehicles`.
"""

import math
from typing import Any

import numpy as np

from simulator.energy import kwh_per_100km
from simulator.runner import ScenarioRun, VehicleRun

NONDETERMINISTIC = ("advisory_compute_ms",)
"""Summary fields that depend on the machine (wall-clock timings)."""


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p99": None, "max": None}
    arr = np.asarray(values, dtype=float)
    return {
        "p50": float(np.percentile(arr, 50)),
        "p99": float(np.percentile(arr, 99)),
        "max": float(arr.max()),
    }


def _warnings(run: VehicleRun, dt_s: float) -> tuple[dict[str, int], dict[str, float]]:
    counts = {"green": 0, "red": 0}
    times = {"green": 0.0, "red": 0.0}
    prev: object = "none"
    warnings = run.columns["warning"]
    for k, w in enumerate(warnings):
        if w in counts:
            if k < len(warnings) - 1:
                times[str(w)] += dt_s
            if w != prev:
                counts[str(w)] += 1
        prev = w
    return counts, times


def vehicle_summary(run: VehicleRun, dt_s: float) -> dict[str, Any]:
    """The summary fields of one (driver, vehicle) run."""
    v = run.array("v_mps")
    a = run.array("a_mps2")
    jerk = run.array("jerk_mps3")[:-1] if len(run.columns["t_s"]) > 1 else np.zeros(1)
    counts, times = _warnings(run, dt_s)
    distance = run.distance_m
    travel = None if run.end_time_s is None else run.end_time_s - run.start_time_s
    aec = run.aec[-1] if run.aec else None
    return {
        "vehicle": run.vehicle_id,
        "travel_time_s": travel,
        "stops": len(run.stops),
        "energy_kwh_per_100km": kwh_per_100km(run.battery_j, distance),
        "aec_kwh_per_100km": aec,
        "red_crossings": sum(1 for c in run.crossings if c.colour == "red"),
        "yellow_crossings": sum(1 for c in run.crossings if c.colour == "yellow"),
        "max_speed_kmh": float(v.max() * 3.6),
        "speeding_s": round(run.speeding_s, 9),
        "max_abs_accel_mps2": float(np.abs(a).max()),
        "rms_jerk_mps3": float(math.sqrt(float(np.mean(jerk * jerk)))),
        "max_abs_jerk_mps3": float(np.abs(jerk).max()),
        "warnings": counts,
        "advisory_compute_ms": _percentiles(run.compute_ms),
        # ours
        "reached_end": run.reached_end,
        "distance_m": distance,
        "energy_kwh": run.battery_j / 3.6e6,
        "motor_energy_kwh": run.motor_j / 3.6e6,
        "friction_brake_kwh": run.friction_brake_j / 3.6e6,
        "stop_signals": [st.signal_id for st in run.stops],
        "crossings": [
            {"signal": c.signal_id, "t_s": c.t_s, "colour": c.colour} for c in run.crossings
        ],
        "guard_interventions": len(run.guard_interventions),
        "guard_signals": [sid for _, sid in run.guard_interventions],
        "friction_limited_steps": run.friction_limited_steps,
        "max_friction_use": run.max_friction_use,
        "warning_time_s": {k: round(x, 9) for k, x in times.items()},
        "advice": {
            "samples_at_edge": run.edge_samples,
            "off_road": run.edge_off_road,
            "advices_computed": len(run.compute_ms) if run.compute_ms else 0,
            "delivered": run.advices_delivered,
        },
        "link": {
            "uplink_sent": run.uplink.sent,
            "uplink_lost": run.uplink.lost,
            "downlink_sent": run.downlink.sent,
            "downlink_lost": run.downlink.lost,
        },
    }


def _aggregate(per: list[dict[str, Any]], runs: list[VehicleRun]) -> dict[str, Any]:
    if len(per) == 1:
        return dict(per[0])
    travel = [p["travel_time_s"] for p in per]
    total_e = sum(r.battery_j for r in runs)
    total_d = sum(r.distance_m for r in runs)
    aecs = [p["aec_kwh_per_100km"] for p in per if p["aec_kwh_per_100km"] is not None]
    jerks = np.concatenate(
        [r.array("jerk_mps3")[:-1] for r in runs if len(r.columns["t_s"]) > 1] or [np.zeros(1)]
    )
    compute = [x for r in runs for x in r.compute_ms]

    def total(key: str) -> Any:
        return sum(p[key] for p in per)

    return {
        "travel_time_s": None if None in travel else float(np.mean(travel)),
        "stops": total("stops"),
        "energy_kwh_per_100km": kwh_per_100km(total_e, total_d),
        "aec_kwh_per_100km": float(np.mean(aecs)) if aecs else None,
        "red_crossings": total("red_crossings"),
        "yellow_crossings": total("yellow_crossings"),
        "max_speed_kmh": max(p["max_speed_kmh"] for p in per),
        "speeding_s": total("speeding_s"),
        "max_abs_accel_mps2": max(p["max_abs_accel_mps2"] for p in per),
        "rms_jerk_mps3": float(math.sqrt(float(np.mean(jerks * jerks)))),
        "max_abs_jerk_mps3": max(p["max_abs_jerk_mps3"] for p in per),
        "warnings": {
            "green": sum(p["warnings"]["green"] for p in per),
            "red": sum(p["warnings"]["red"] for p in per),
        },
        "advisory_compute_ms": _percentiles(compute),
        "reached_end": all(p["reached_end"] for p in per),
        "distance_m": total_d,
        "energy_kwh": total_e / 3.6e6,
        "guard_interventions": total("guard_interventions"),
        "friction_limited_steps": total("friction_limited_steps"),
        "max_friction_use": max(p["max_friction_use"] for p in per),
    }


def summarize(result: ScenarioRun) -> dict[str, dict[str, Any]]:
    """summary.json: one object per driver, keyed by driver name (see the module docstring)."""
    out: dict[str, dict[str, Any]] = {}
    dt = result.config.dt_s
    for name, runs in result.runs.items():
        per = [vehicle_summary(r, dt) for r in runs]
        obj = _aggregate(per, runs)
        obj.pop("vehicle", None)
        obj["vehicles"] = {
            p["vehicle"]: {k: x for k, x in p.items() if k != "vehicle"} for p in per
        }
        obj["run"] = {
            "scenario": result.scenario.name,
            "seed": result.config.seed,
            "dt_s": dt,
            "vehicles": len(runs),
        }
        out[name] = obj
    return out


def reduction_pct(baseline: float | None, other: float | None) -> float | None:
    """Relative reduction of `other` against `baseline`, % (None if either is missing)."""
    if baseline is None or other is None or baseline == 0.0:
        return None
    return 100.0 * (baseline - other) / baseline
