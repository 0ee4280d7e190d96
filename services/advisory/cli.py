"""`tla advise SCENARIO.json --t T --s S --v-kmh V [--mu MU] [--json]`: one MTLA decision.

The vehicle is at abscissa S (m) with speed V (km/h) at scenario time T (s); the signals follow
the scenario's fixed-time plans (`signal_state_from_plan` at T), the speed limit and minimum
speed are the scenario road's, comfort limits come from its `vehicle_model`, friction from its
spans (or `--mu` everywhere). Prints one `Advisory`.
"""

import math
import time

import click

from services.advisory.mtla import Corridor, MtlaParams, advise_mtla
from services.common.signal_timing import signal_state_from_plan
from services.contract import FrictionCell, FrictionProfile
from services.contract.scenario import DEFAULT_MU, KMH, Scenario, ScenarioError, load_scenario
from services.geometry import road_from_scenario

FRICTION_CELL_M = 1.0
"""Cell length used to turn scenario friction spans into a `FrictionProfile`, m."""


def friction_from_scenario(
    scenario: Scenario, t_s: float, mu: float | None = None
) -> FrictionProfile:
    """The scenario's friction as a `FrictionProfile` of 1 m cells (each cell takes the lowest
    μ of the spans touching it); `mu` overrides it everywhere."""
    road_id = scenario.road.id
    if mu is not None:
        return FrictionProfile(road_id=road_id, cell_m=FRICTION_CELL_M, cells=[], default_mu=mu)
    bounds = sorted({b for span in scenario.friction for b in (span.from_m, span.to_m)})
    cells = []
    n_cells = math.ceil(scenario.road.length_m / FRICTION_CELL_M)
    for k in range(n_cells):
        a, b = k * FRICTION_CELL_M, (k + 1) * FRICTION_CELL_M
        points = [a, *(x for x in bounds if a < x < b)]
        cell_mu = min(scenario.mu_at(x) for x in points)
        if cell_mu != DEFAULT_MU:
            cells.append(FrictionCell(from_m=a, mu=cell_mu, confidence=1.0, updated_at=t_s))
    return FrictionProfile(
        road_id=road_id, cell_m=FRICTION_CELL_M, cells=cells, default_mu=DEFAULT_MU
    )


def scenario_corridor(scenario: Scenario, t_s: float, mu: float | None = None) -> Corridor:
    """The `Corridor` of a scenario at time t_s (s): road, fixed-time signal states, friction."""
    road = road_from_scenario(scenario)
    states = [
        signal_state_from_plan(sig.id, road.road_id, sig.s_m, sig.plan(), t_s)
        for sig in scenario.signals
    ]
    return Corridor.from_map(road, states, friction_from_scenario(scenario, t_s, mu))


@click.command()
@click.argument("scenario_path", metavar="SCENARIO.json", type=click.Path(dir_okay=False))
@click.option("--t", "t_s", type=float, required=True, help="Scenario time, s.")
@click.option("--s", "s_m", type=float, required=True, help="Vehicle abscissa (front), m.")
@click.option("--v-kmh", type=click.FloatRange(min=0.0), required=True, help="Speed, km/h.")
@click.option(
    "--mu", type=click.FloatRange(min=0.0, max=1.5), default=None, help="Friction everywhere."
)
@click.option("--vehicle", default=None, help="Vehicle id (default: the scenario's first).")
@click.option("--json", "as_json", is_flag=True, help="Print the Advisory as JSON.")
def advise(  # noqa: PLR0917 (click passes options as arguments)
    scenario_path: str,
    t_s: float,
    s_m: float,
    v_kmh: float,
    mu: float | None,
    vehicle: str | None,
    as_json: bool,
) -> None:
    """One non-optimal MTLA decision for a vehicle on a scenario's road."""
    for name, value in (("--t", t_s), ("--s", s_m), ("--v-kmh", v_kmh)):
        if not math.isfinite(value):
            raise click.BadParameter(f"must be finite, got {value}", param_hint=name)
    try:
        scenario = load_scenario(scenario_path)
    except ScenarioError as exc:
        raise click.ClickException(str(exc)) from exc
    model = scenario.vehicle_model
    params = MtlaParams(a_comfort_mps2=model.a_comfort_mps2, d_comfort_mps2=model.d_comfort_mps2)
    corridor = scenario_corridor(scenario, t_s, mu)
    start = time.perf_counter()
    result = advise_mtla(corridor, s_m, v_kmh * KMH, t_s, params)
    compute_ms = (time.perf_counter() - start) * 1e3
    vehicle_id = vehicle if vehicle is not None else scenario.vehicles[0].id
    try:
        advisory = result.to_advisory(vehicle_id, t_s, compute_ms, road_id=corridor.road.road_id)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--vehicle") from exc
    if as_json:
        click.echo(advisory.model_dump_json())
        return
    v_ref = "-" if result.v_ref_mps is None else f"{result.v_ref_mps / KMH:.1f} km/h"
    a_ref = "-" if result.a_ref_mps2 is None else f"{result.a_ref_mps2:+.2f} m/s^2"
    passes = ", ".join(
        f"{p.signal_id} green {p.green_index} at t={p.arrival_s:.1f} s" for p in result.targets
    )
    click.echo(
        f"warning={result.warning} reason={result.reason} v_ref={v_ref} a_ref={a_ref} "
        f"passes=[{passes}]"
    )
