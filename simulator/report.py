"""What `tla scenario run` writes (SCENARIOS.md, "What a run writes"):

- `summary.json` — `simulator.metrics.summarize`, one object per driver;
- `<driver>.csv` per driver (`<driver>-<vehicle>.csv` when the scenario has several vehicles),
  the trace rows of `simulator.runner` with exactly the columns of `COLUMNS` (an empty field is
  a missing value, e.g. no v_ref);
- `report.html` — self-contained (PNG figures embedded as base64, made with matplotlib's Agg
  backend): the paper's figures with the drivers side by side on each plot — abscissa, speed and
  acceleration over time, average energy consumption (eq. AEC) — and a time–space diagram with
  each light's phases as green/red bars at its stop line and every trajectory.
"""

import base64
import csv
import html
import io
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.axes import Axes

from simulator.metrics import reduction_pct, summarize
from simulator.runner import COLUMNS, ScenarioRun, VehicleRun

FIGURES = (
    ("abscissa", "Abscissa of the front over time"),
    ("speed", "Speed over time"),
    ("acceleration", "Acceleration over time"),
    ("energy", "Average energy consumption (paper eq. AEC)"),
    ("time-space", "Time–space diagram with the signal phases"),
)
"""(id, title) of every figure in report.html, in order."""

DRIVER_COLOURS = ("#1f4e9c", "#d95f02", "#7570b3", "#1b9e77", "#e7298a", "#66a61e")
PHASE_COLOURS = {"green": "#2ca02c", "yellow": "#ffbf00", "red": "#d62728"}


def csv_name(driver: str, vehicle_id: str, n_vehicles: int) -> str:
    """File name of one trace: `<driver>.csv`, or `<driver>-<vehicle>.csv` with several."""
    return f"{driver}.csv" if n_vehicles == 1 else f"{driver}-{vehicle_id}.csv"


def _cell(x: float | str | None) -> str:
    if x is None:
        return ""
    if isinstance(x, str):
        return x
    return repr(float(x))


def write_csv(run: VehicleRun, path: Path) -> None:
    """One row per simulation step, the columns of SCENARIOS.md."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)
        cols = [run.columns[c] for c in COLUMNS]
        for row in zip(*cols, strict=True):
            writer.writerow([_cell(x) for x in row])


def _colour(k: int) -> str:
    return DRIVER_COLOURS[k % len(DRIVER_COLOURS)]


def _each_run(result: ScenarioRun) -> list[tuple[str, str, VehicleRun]]:
    out = []
    many = len(result.scenario.vehicles) > 1
    for k, (name, runs) in enumerate(result.runs.items()):
        for run in runs:
            label = f"{name} / {run.vehicle_id}" if many else name
            out.append((label, _colour(k), run))
    return out


def _png(draw: Callable[[Axes], None], height: float = 3.6) -> str:
    fig, ax = plt.subplots(figsize=(9.0, height), dpi=100)
    try:
        draw(ax)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _figures(result: ScenarioRun) -> dict[str, str]:
    runs = _each_run(result)
    lines = [(c.signal_id, c.s_m) for c in result.signals]
    t_lo = min((float(r.columns["t_s"][0]) for _, _, r in runs), default=0.0)  # type: ignore[arg-type]
    t_hi = max((float(r.columns["t_s"][-1]) for _, _, r in runs), default=1.0)  # type: ignore[arg-type]

    def abscissa(ax: Axes) -> None:
        for sid, s in lines:
            ax.axhline(s, color="grey", lw=0.8, ls=":")
            ax.annotate(sid, (t_lo, s), fontsize=7, color="grey", va="bottom")
        for label, col, r in runs:
            ax.plot(r.array("t_s"), r.array("s_m"), color=col, label=label)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("abscissa s (m)")
        ax.legend(loc="upper left")

    def speed(ax: Axes) -> None:
        limit = result.road.speed_limit[0].limit_mps * 3.6
        ax.axhline(limit, color="black", lw=0.8, ls="--", label="speed limit")
        for label, col, r in runs:
            ax.plot(r.array("t_s"), r.array("v_mps") * 3.6, color=col, label=label)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("speed (km/h)")
        ax.legend(loc="lower right")

    def acceleration(ax: Axes) -> None:
        for label, col, r in runs:
            ax.plot(r.array("t_s"), r.array("a_mps2"), color=col, label=label, lw=1.0)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("acceleration (m/s²)")
        ax.legend(loc="lower right")

    def energy(ax: Axes) -> None:
        for label, col, r in runs:
            aec = [math.nan if x is None else x for x in r.aec]
            ax.plot(r.array("t_s"), aec, color=col, label=f"{label}: A.E.C.")
            dist = r.array("s_m") - r.start_s_m
            e = r.array("energy_kwh")
            with_dist = dist > 1.0
            ratio = [(e[k] / dist[k] * 1e5) if with_dist[k] else math.nan for k in range(len(dist))]
            ax.plot(
                r.array("t_s"),
                ratio,
                color=col,
                ls="--",
                lw=0.9,
                label=f"{label}: battery energy / distance",
            )
        ax.set_xlabel("time (s)")
        ax.set_ylabel("kWh/100 km")
        ax.legend(loc="upper right", fontsize=8)

    def time_space(ax: Axes) -> None:
        for ctrl in result.signals:
            for ph in ctrl.phases(t_lo, t_hi):
                ax.plot(
                    [ph.start_s, ph.end_s],
                    [ctrl.s_m, ctrl.s_m],
                    color=PHASE_COLOURS[ph.colour],
                    lw=5,
                    solid_capstyle="butt",
                )
            ax.annotate(ctrl.signal_id, (t_hi, ctrl.s_m), fontsize=7, va="bottom", ha="right")
        for label, col, r in runs:
            ax.plot(r.array("t_s"), r.array("s_m"), color=col, label=label)
        ax.set_xlim(t_lo, t_hi)
        ax.set_ylim(0.0, result.road.length_m)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("abscissa s (m)")
        ax.legend(loc="upper left")

    draws: dict[str, Callable[[Axes], None]] = {
        "abscissa": abscissa,
        "speed": speed,
        "acceleration": acceleration,
        "energy": energy,
        "time-space": time_space,
    }
    return {fid: _png(draws[fid], 4.8 if fid == "time-space" else 3.6) for fid, _ in FIGURES}


def _fmt(x: Any) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.3g}" if abs(x) < 1e4 else f"{x:.0f}"
    return html.escape(str(x))


SUMMARY_ROWS = (
    ("travel_time_s", "travel time (s)"),
    ("stops", "stops"),
    ("energy_kwh_per_100km", "battery energy (kWh/100 km)"),
    ("aec_kwh_per_100km", "A.E.C., eq. AEC (kWh/100 km)"),
    ("red_crossings", "red crossings"),
    ("yellow_crossings", "yellow crossings"),
    ("max_speed_kmh", "max speed (km/h)"),
    ("speeding_s", "time above the limit (s)"),
    ("max_abs_accel_mps2", "max |a| (m/s²)"),
    ("rms_jerk_mps3", "RMS jerk (m/s³)"),
    ("max_abs_jerk_mps3", "max |jerk| (m/s³)"),
    ("guard_interventions", "guard interventions"),
)


def render_html(result: ScenarioRun, summary: dict[str, dict[str, Any]]) -> str:
    """The whole report page."""
    figs = _figures(result)
    drivers = list(summary)
    head = "".join(f"<th>{html.escape(d)}</th>" for d in drivers)
    rows = []
    for key, title in SUMMARY_ROWS:
        cells = "".join(f"<td>{_fmt(summary[d].get(key))}</td>" for d in drivers)
        rows.append(f"<tr><th>{html.escape(title)}</th>{cells}</tr>")
    warn = "".join(
        f"<td>{summary[d]['warnings']['green']} / {summary[d]['warnings']['red']}</td>"
        for d in drivers
    )
    rows.append(f"<tr><th>warnings green / red</th>{warn}</tr>")
    comp = "".join(
        f"<td>{_fmt(summary[d]['advisory_compute_ms']['p50'])} / "
        f"{_fmt(summary[d]['advisory_compute_ms']['p99'])}</td>"
        for d in drivers
    )
    rows.append(f"<tr><th>advice compute p50 / p99 (ms)</th>{comp}</tr>")
    notes = []
    if "baseline" in summary:
        base = summary["baseline"]
        for d in drivers:
            if d == "baseline":
                continue
            red_e = reduction_pct(base["energy_kwh_per_100km"], summary[d]["energy_kwh_per_100km"])
            red_a = reduction_pct(base["aec_kwh_per_100km"], summary[d]["aec_kwh_per_100km"])
            notes.append(
                f"<li>{html.escape(d)} vs baseline: battery energy {_fmt(red_e)} % lower, "
                f"A.E.C. {_fmt(red_a)} % lower (the paper: 37.3 % non-optimal, 38 % optimal)</li>"
            )
    sc = result.scenario
    figures = "\n".join(
        f'<figure id="fig-{fid}"><img alt="{html.escape(title)}" '
        f'src="data:image/png;base64,{figs[fid]}"><figcaption>{html.escape(title)}'
        f"</figcaption></figure>"
        for fid, title in FIGURES
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>{html.escape(sc.name)} — scenario report</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em; max-width: 960px; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
th, td {{ border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: right; }}
th:first-child {{ text-align: left; }}
figure {{ margin: 1.5em 0; }} img {{ max-width: 100%; }}
figcaption {{ font-size: 0.9em; color: #444; }}
</style></head><body>
<h1>{html.escape(sc.name)}</h1>
<p>{html.escape(sc.description)}</p>
<p>Seed {result.config.seed}, control step {result.config.dt_s:g} s, duration {sc.duration_s:g} s,
network {sc.network.latency_ms:g} ms / {100 * sc.network.loss:g} % loss.
Drivers: {html.escape(", ".join(drivers))}.</p>
<table><tr><th></th>{head}</tr>
{"".join(rows)}
</table>
<ul>{"".join(notes)}</ul>
<p>The paper reports an A.E.C. of 15 kWh/100 km for driver 1 and 9.4 for driver 2 (CarMaker,
P = T·ω). The figures here come from this scenario's vehicle model (an EV that regenerates
braking energy) and are not tuned to the paper's; docs/simulator.md explains the differences.</p>
{figures}
</body></html>
"""


def write_outputs(result: ScenarioRun, out_dir: Path) -> list[Path]:
    """Write summary.json, the CSVs and report.html into `out_dir`; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(result)
    written: list[Path] = []
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    written.append(path)
    n = len(result.scenario.vehicles)
    for name, runs in result.runs.items():
        for run in runs:
            path = out_dir / csv_name(name, run.vehicle_id, n)
            write_csv(run, path)
            written.append(path)
    path = out_dir / "report.html"
    path.write_text(render_html(result, summary), encoding="utf-8")
    written.append(path)
    return written
