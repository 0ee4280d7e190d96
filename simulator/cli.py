"""`tla scenario run FILE --driver baseline|mtla|nmpc|all [--out DIR] [--seed N] [--dt S]
[--via-zenoh [--connect EP] [--site S] [--mode mtla|nmpc] [--deadline S]]`.

Everything is checked before anything runs: the scenario file (`load_scenario`, a message per
offending field), the drivers (known, registered, importable), the step and the sensor
options. Then every (driver, vehicle) pair runs in process (`simulator.runner`) and the outputs
of SCENARIOS.md are written (`simulator.report`). Exit status 0 on success, 1 for a scenario
that cannot run, 2 for a bad argument.

With `--via-zenoh` the advised drivers run in lock-step through the real services
(`simulator.lockstep`): its own (an embedded Zenoh peer with the active map and the advisory),
or running ones with `--connect` (or `--zenoh-config`); `--mode` is then the running advisory's
mode (default mtla) and `--driver all` means baseline and that driver. The outputs are the same,
summary.json adding `via_zenoh` and, for the advised drivers, a `zenoh` object (misses, late
advisories, round trip, steps per second). Exit status 1 if the services do not answer.
"""

from pathlib import Path
from typing import Any

import click
from click.core import ParameterSource

from services.common.cli_options import (
    check_cli_id,
    dt_option,
    rate_option,
    seed_option,
    site_option,
)
from services.common.zenoh_setup import ZenohSettings, zenoh_options
from services.contract.scenario import Scenario, ScenarioError, load_scenario
from simulator.drivers import DRIVERS, DriverUnavailableError, make_driver
from simulator.lockstep import (
    LockstepError,
    ZenohRunOptions,
    advised_via_zenoh,
    run_via_zenoh,
    write_zenoh_outputs,
    zenoh_summary,
)
from simulator.metrics import reduction_pct, summarize
from simulator.remote_driver import ADVISED
from simulator.report import write_outputs
from simulator.runner import RunConfig, check_runnable, run_scenario
from simulator.sensors import SensorConfig

KNOWN_DRIVERS = ("baseline", "mtla", "nmpc")
"""Driver names the command knows of; `all` runs every registered one."""


def resolve_drivers(requested: tuple[str, ...]) -> list[str]:
    """The registry names to run, in order, without duplicates (click.BadParameter if not)."""
    names: list[str] = []
    for item in requested or ("all",):
        for name in (x.strip() for x in item.split(",")):
            if not name:
                continue
            expanded = list(DRIVERS) if name == "all" else [name]
            for n in expanded:
                if n not in DRIVERS:
                    hint = (
                        f"driver {n!r} is not available yet (registered: {', '.join(DRIVERS)})"
                        if n in KNOWN_DRIVERS
                        else f"unknown driver {n!r} (registered: {', '.join(DRIVERS)}, all)"
                    )
                    raise click.BadParameter(hint, param_hint="'--driver'")
                if n not in names:
                    names.append(n)
    if not names:
        raise click.BadParameter("no driver given", param_hint="'--driver'")
    for n in names:
        try:
            make_driver(n)
        except DriverUnavailableError as exc:
            raise click.BadParameter(f"driver {n!r} cannot be loaded: {exc}") from exc
    return names


@click.group()
def scenario() -> None:
    """Run scenario files (docs: SCENARIOS.md)."""


@scenario.command("run")
@click.argument("file", type=click.Path(path_type=Path, dir_okay=False))
@click.option(
    "--driver",
    "drivers",
    multiple=True,
    metavar="NAME",
    help="baseline, mtla, nmpc or all (repeatable, or comma-separated; default: all).",
)
@click.option(
    "--out",
    type=click.Path(path_type=Path, file_okay=False),
    default=None,
    help="Output directory (default: ./scenario-runs/<scenario name>).",
)
@seed_option
@dt_option()
@rate_option("--gps-hz", 10.0, "GPS rate, Hz.")
@click.option(
    "--gps-noise",
    "gps_noise_m",
    type=click.FloatRange(min=0.0),
    default=0.0,
    show_default=True,
    help="GPS position noise σ per axis, m.",
)
@rate_option("--can-hz", 10.0, "CAN rate, Hz.")
@rate_option("--tyre-hz", 1.0, "Smart-tyre rate, Hz.")
@click.option(
    "--tyre-noise",
    type=click.FloatRange(min=0.0),
    default=0.02,
    show_default=True,
    help="Smart-tyre μ noise σ.",
)
@click.option("--quiet", is_flag=True, help="No progress bar and no summary on stdout.")
@click.option(
    "--via-zenoh",
    is_flag=True,
    help="Advised drivers in lock-step through the real services (own ones unless --connect).",
)
@site_option("Edge site id (--via-zenoh).")
@click.option(
    "--mode",
    "advice_mode",
    type=click.Choice(["mtla", "nmpc"]),
    default=None,
    help="Advisory mode (--via-zenoh; default: each advised driver's own, mtla with --connect).",
)
@click.option(
    "--deadline",
    "deadline_s",
    type=click.FloatRange(min=0.0, min_open=True),
    default=2.0,
    show_default=True,
    help="Wall time a step waits for its advisories, s (--via-zenoh).",
)
@zenoh_options(mode_alias=False)
def run(  # noqa: PLR0917 (click passes options as arguments)
    file: Path,
    drivers: tuple[str, ...],
    out: Path | None,
    seed: int,
    dt_s: float,
    gps_hz: float,
    gps_noise_m: float,
    can_hz: float,
    tyre_hz: float,
    tyre_noise: float,
    quiet: bool,
    via_zenoh: bool,
    site: str,
    advice_mode: str | None,
    deadline_s: float,
    zenoh_settings: ZenohSettings,
) -> None:
    """Run scenario FILE with each driver and write summary.json, the CSVs and report.html."""
    try:
        scen = load_scenario(file)
    except ScenarioError as exc:
        raise click.ClickException(str(exc)) from exc
    names = resolve_drivers(drivers)
    zenoh_run = None
    if via_zenoh:
        zenoh_run = _zenoh_options(
            names,
            drivers,
            site=site,
            advice_mode=advice_mode,
            deadline_s=deadline_s,
            settings=zenoh_settings,
        )
        names = [n for n in names if n not in ADVISED or n in _zenoh_drivers(zenoh_run, names)]
    else:
        _refuse_without_via_zenoh()
    try:
        check_runnable(scen, names)
    except ScenarioError as exc:
        raise click.ClickException(str(exc)) from exc
    sensors = SensorConfig(
        gps_hz=gps_hz,
        gps_noise_m=gps_noise_m,
        can_hz=can_hz,
        tyre_hz=tyre_hz,
        tyre_mu_noise=tyre_noise,
    )
    config = RunConfig(dt_s=dt_s, seed=seed, sensors=sensors, progress=not quiet)
    out_dir = out if out is not None else Path("scenario-runs") / scen.name
    if out_dir.exists() and not out_dir.is_dir():
        raise click.BadParameter(f"{out_dir} exists and is not a directory", param_hint="'--out'")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise click.BadParameter(f"cannot create {out_dir}: {exc}", param_hint="'--out'") from exc
    _execute(scen, names, config, out_dir, quiet, zenoh_run)


def _connected(settings: ZenohSettings) -> bool:
    return bool(settings.connect) or settings.zenoh_config is not None


def _zenoh_drivers(options: ZenohRunOptions, names: list[str]) -> list[str]:
    fixed = options.mode
    return [n for n in names if n in ADVISED and (fixed is None or n == fixed)]


def _zenoh_options(
    names: list[str],
    requested: tuple[str, ...],
    *,
    site: str,
    advice_mode: str | None,
    deadline_s: float,
    settings: ZenohSettings,
) -> ZenohRunOptions:
    """The lock-step options, checked against the drivers (click.BadParameter if not)."""
    site = check_cli_id(site, "--site")
    connected = _connected(settings)
    mode = advice_mode or ("mtla" if connected else None)
    explicit = [n for n in names if n in ADVISED and any(n in r for r in requested)]
    try:
        advised_via_zenoh(explicit, mode)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="'--driver'") from exc
    return ZenohRunOptions(
        site=site,
        mode=mode,
        connect=settings if connected else None,
        listen=() if connected else tuple(settings.listen),
        deadline_s=deadline_s,
    )


def _refuse_without_via_zenoh() -> None:
    ctx = click.get_current_context()
    for name, flag in (
        ("site", "--site"),
        ("advice_mode", "--mode"),
        ("deadline_s", "--deadline"),
        ("connect", "--connect"),
        ("listen", "--listen"),
        ("zenoh_config", "--zenoh-config"),
    ):
        if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE:
            raise click.BadParameter("only with --via-zenoh", param_hint=f"'{flag}'")


def _execute(  # noqa: PLR0917
    scen: Scenario,
    names: list[str],
    config: RunConfig,
    out_dir: Path,
    quiet: bool,
    zenoh_run: ZenohRunOptions | None = None,
) -> None:
    """Run in process (or in lock-step through Zenoh) and write the outputs."""
    if zenoh_run is None:
        result = run_scenario(scen, names, config)
        write_outputs(result, out_dir)
        extra: dict[str, dict[str, Any]] = {}
    else:
        try:
            zrun = run_via_zenoh(scen, names, config, zenoh_run)
        except LockstepError as exc:
            raise click.ClickException(str(exc)) from exc
        result = zrun.result
        write_zenoh_outputs(zrun, out_dir)
        extra = zenoh_summary(zrun)
    if quiet:
        return
    summary = summarize(result)
    base = summary.get("baseline", {}).get("energy_kwh_per_100km")
    for name, obj in summary.items():
        energy = obj["energy_kwh_per_100km"]
        line = (
            f"{name}: stops {obj['stops']}, red crossings {obj['red_crossings']}, "
            f"travel {_num(obj['travel_time_s'], 's')}, energy {_num(energy, 'kWh/100 km')}, "
            f"A.E.C. {_num(obj['aec_kwh_per_100km'], 'kWh/100 km')}"
        )
        red = reduction_pct(base, energy) if name != "baseline" else None
        if red is not None:
            line += f" ({red:.1f} % less than baseline)"
        click.echo(line)
        z = extra.get(name, {}).get("zenoh")
        if z is not None:
            rt = z["round_trip_ms"]["p50"]
            click.echo(
                f"  via Zenoh ({z['services']}, site {z['site']}): {z['fixes']} fixes, "
                f"{z['misses']} missed, {z['late']} late; round trip p50 "
                f"{_num(rt, 'ms')}; {z['steps_per_s'] or 0:.0f} steps/s"
            )
    click.echo(f"wrote {out_dir}")


def _num(x: float | None, unit: str) -> str:
    return "—" if x is None else f"{x:.2f} {unit}"
