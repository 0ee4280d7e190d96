"""Scenario files (SCENARIOS.md): the paper scenario loads; every invalid file is refused with a
`ScenarioError` naming the field, before anything runs."""

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from services.contract.scenario import (
    DEFAULT_MU,
    KMH,
    Scenario,
    ScenarioError,
    VehicleModel,
    load_scenario,
    parse_scenario,
)

DELETE = object()
Path_ = tuple[str | int, ...]


@pytest.fixture(scope="module")
def paper_data(paper_scenario_path: Path) -> dict[str, Any]:
    data = json.loads(paper_scenario_path.read_text(encoding="utf-8"))
    assert isinstance(data, dict)
    return data


def _edit(data: dict[str, Any], *edits: tuple[Path_, Any]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    for path, value in edits:
        target: Any = out
        for part in path[:-1]:
            target = target[part]
        if value is DELETE:
            del target[path[-1]]
        else:
            target[path[-1]] = value
    return out


def _load(tmp_path: Path, data: Any) -> Scenario:
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return load_scenario(path)


def test_paper_scenario_loads(paper_scenario: Scenario) -> None:
    s = paper_scenario
    assert s.name == "paper-corridor-4tl"
    assert (s.origin.lat, s.origin.lon) == (45.503, 9.156)
    assert s.road.id == "corridor"
    assert s.road.length_m == 1500.0
    assert s.road.heading_deg == 90.0
    assert s.road.speed_limit_kmh == 50.0
    assert s.road.min_speed_kmh == 20.0
    assert s.road.polyline is None
    assert [(g.id, g.s_m, g.offset_s) for g in s.signals] == [
        ("TL1", 300.0, 0.0),
        ("TL2", 650.0, 18.0),
        ("TL3", 1000.0, 5.0),
        ("TL4", 1350.0, 50.0),
    ]
    for sig in s.signals:
        assert sig.cycle_s == 75.0
        assert [p.state for p in sig.phases] == ["green", "red"]
        plan = sig.plan()
        assert (plan.cycle_s, plan.offset_s, plan.phases) == (75.0, sig.offset_s, sig.phases)
    assert [v.id for v in s.vehicles] == ["ego"]
    assert s.vehicles[0].v0_kmh == 40.0
    assert s.duration_s == 400.0
    assert (s.network.latency_ms, s.network.loss) == (10.0, 0.001)
    assert s.vehicle_model == VehicleModel()
    assert s.mu_at(700.0) == 0.9


def test_paper_scenario_is_the_one_shipped_in_the_repository(paper_scenario_path: Path) -> None:
    repo = Path(__file__).resolve().parents[3]
    assert paper_scenario_path == repo / "scenarios" / "paper-corridor-4tl.json"


def test_vehicle_model_defaults_are_a_compact_ev() -> None:
    vm = VehicleModel()
    assert vm.mass_kg == 1500.0
    assert vm.f_min_n < 0.0 < vm.f_max_n
    assert 0.0 < vm.regen_efficiency <= vm.traction_efficiency <= 1.0
    assert vm.a_max_mps2 >= vm.a_comfort_mps2
    assert abs(KMH * 3.6 - 1.0) < 1e-12
    assert DEFAULT_MU == 0.9


def test_partial_vehicle_model_keeps_the_other_defaults(
    tmp_path: Path, paper_data: dict[str, Any]
) -> None:
    s = _load(tmp_path, _edit(paper_data, (("vehicle_model",), {"mass_kg": 1800.0})))
    assert s.vehicle_model.mass_kg == 1800.0
    assert s.vehicle_model.drag_coefficient == VehicleModel().drag_coefficient


def test_unknown_fields_are_ignored(tmp_path: Path, paper_data: dict[str, Any]) -> None:
    s = _load(tmp_path, _edit(paper_data, (("weather",), "rain"), (("road", "lanes"), 2)))
    assert s.road.length_m == 1500.0


def test_friction_later_span_overrides(tmp_path: Path, paper_data: dict[str, Any]) -> None:
    spans = [{"from_m": 0, "to_m": 1500, "mu": 0.8}, {"from_m": 400, "to_m": 500, "mu": 0.2}]
    s = _load(tmp_path, _edit(paper_data, (("friction",), spans)))
    assert (s.mu_at(399.9), s.mu_at(400.0), s.mu_at(499.9), s.mu_at(500.0)) == (0.8, 0.2, 0.2, 0.8)
    s = _load(tmp_path, _edit(paper_data, (("friction",), [])))
    assert s.mu_at(100.0) == DEFAULT_MU


def test_polyline_road_loads(tmp_path: Path, paper_data: dict[str, Any]) -> None:
    line = [[45.503, 9.156], [45.504, 9.157], [45.504, 9.160]]
    s = _load(tmp_path, _edit(paper_data, (("road", "polyline"), line)))
    assert s.road.polyline == [tuple(p) for p in line]


def test_polyline_may_start_within_a_metre_of_the_origin(
    tmp_path: Path, paper_data: dict[str, Any]
) -> None:
    line = [[45.503004, 9.156], [45.504, 9.157]]  # 0.45 m north of the origin
    s = _load(tmp_path, _edit(paper_data, (("road", "polyline"), line)))
    assert s.road.polyline is not None and len(s.road.polyline) == 2


def test_signals_by_s(tmp_path: Path, paper_data: dict[str, Any]) -> None:
    shuffled = list(reversed(paper_data["signals"]))
    s = _load(tmp_path, _edit(paper_data, (("signals",), shuffled)))
    assert [g.id for g in s.signals_by_s()] == ["TL1", "TL2", "TL3", "TL4"]


# (edits, text the message must contain)
INVALID: list[tuple[str, list[tuple[Path_, Any]], list[str]]] = [
    # missing fields
    ("no road", [(("road",), DELETE)], ["road: Field required"]),
    ("no origin", [(("origin",), DELETE)], ["origin: Field required"]),
    ("no vehicles", [(("vehicles",), DELETE)], ["vehicles: Field required"]),
    ("no duration", [(("duration_s",), DELETE)], ["duration_s: Field required"]),
    ("no name", [(("name",), DELETE)], ["name: Field required"]),
    ("no road length", [(("road", "length_m"), DELETE)], ["road.length_m: Field required"]),
    ("no road id", [(("road", "id"), DELETE)], ["road.id: Field required"]),
    ("no limit", [(("road", "speed_limit_kmh"), DELETE)], ["road.speed_limit_kmh"]),
    ("no cycle", [(("signals", 0, "cycle_s"), DELETE)], ["signals[0].cycle_s: Field required"]),
    ("no phases", [(("signals", 2, "phases"), DELETE)], ["signals[2].phases: Field required"]),
    ("no lat", [(("origin", "lat"), DELETE)], ["origin.lat: Field required"]),
    ("no v0", [(("vehicles", 0, "v0_kmh"), DELETE)], ["vehicles[0].v0_kmh: Field required"]),
    (
        "no duration_s of phase",
        [(("signals", 1, "phases", 0, "duration_s"), DELETE)],
        ["signals[1].phases[0].duration_s"],
    ),
    # negative lengths and other negative quantities
    ("negative road", [(("road", "length_m"), -1500.0)], ["road.length_m"]),
    ("zero road", [(("road", "length_m"), 0.0)], ["road.length_m"]),
    (
        "negative duration",
        [(("signals", 0, "phases", 0, "duration_s"), -40.0)],
        ["signals[0].phases[0].duration_s"],
    ),
    ("negative cycle", [(("signals", 0, "cycle_s"), -75.0)], ["signals[0].cycle_s"]),
    ("negative friction start", [(("friction", 0, "from_m"), -5.0)], ["friction[0].from_m"]),
    ("negative sim time", [(("duration_s",), -1.0)], ["duration_s"]),
    ("negative speed", [(("vehicles", 0, "v0_kmh"), -40.0)], ["vehicles[0].v0_kmh"]),
    ("negative start", [(("vehicles", 0, "start_s_m"), -1.0)], ["vehicles[0].start_s_m"]),
    ("negative latency", [(("network", "latency_ms"), -10.0)], ["network.latency_ms"]),
    ("loss of one", [(("network", "loss"), 1.0)], ["network.loss"]),
    ("negative mass", [(("vehicle_model",), {"mass_kg": -1.0})], ["vehicle_model.mass_kg"]),
    ("positive brake", [(("vehicle_model",), {"f_min_n": 100.0})], ["vehicle_model.f_min_n"]),
    # signals outside the road
    (
        "signal past the end",
        [(("signals", 3, "s_m"), 1600.0)],
        ["signals[3].s_m", "outside the road"],
    ),
    ("signal at the end", [(("signals", 3, "s_m"), 1500.0)], ["signals[3].s_m"]),
    ("signal before start", [(("signals", 0, "s_m"), -10.0)], ["signals[0].s_m"]),
    ("signal at the start", [(("signals", 0, "s_m"), 0.0)], ["signals[0].s_m"]),
    (
        "road shorter than signals",
        [(("road", "length_m"), 1000.0)],
        ["signals[2].s_m", "signals[3].s_m"],
    ),
    # phases not summing to the cycle
    (
        "phases short",
        [(("signals", 1, "phases", 0, "duration_s"), 30.0)],
        ["signals[1]", "phases sum to 70 s but cycle_s is 75 s"],
    ),
    ("phases long", [(("signals", 0, "cycle_s"), 60.0)], ["signals[0]", "cycle_s is 60 s"]),
    ("no phase", [(("signals", 0, "phases"), [])], ["signals[0].phases"]),
    # unknown states
    ("blue", [(("signals", 0, "phases", 1, "state"), "blue")], ["signals[0].phases[1].state"]),
    ("dark", [(("signals", 2, "phases", 0, "state"), "dark")], ["signals[2].phases[0].state"]),
    ("Green", [(("signals", 3, "phases", 0, "state"), "Green")], ["signals[3].phases[0].state"]),
    # friction outside [0, 1.5] or outside the road
    ("mu high", [(("friction", 0, "mu"), 1.6)], ["friction[0].mu"]),
    ("mu negative", [(("friction", 0, "mu"), -0.1)], ["friction[0].mu"]),
    ("mu NaN", [(("friction", 0, "mu"), float("nan"))], ["friction[0].mu"]),
    ("friction past end", [(("friction", 0, "to_m"), 2000.0)], ["friction[0].to_m"]),
    (
        "friction reversed",
        [(("friction", 0), {"from_m": 500, "to_m": 100, "mu": 0.5})],
        ["friction[0]", "to_m"],
    ),
    # other fields
    ("lat out of range", [(("origin", "lat"), 91.0)], ["origin.lat"]),
    ("lon out of range", [(("origin", "lon"), -190.0)], ["origin.lon"]),
    (
        "bad polyline point",
        [(("road", "polyline"), [[45.5, 9.1], [95.0, 9.1]])],
        ["road", "polyline[1]"],
    ),
    ("one-point polyline", [(("road", "polyline"), [[45.5, 9.1]])], ["road.polyline"]),
    (
        "polyline elsewhere",
        [(("road", "polyline"), [[45.504, 9.156], [45.505, 9.156]])],
        ["road.polyline[0]", "111.3 m from the origin"],
    ),
    (
        "repeated vertex",
        [(("road", "polyline"), [[45.503, 9.156], [45.504, 9.157], [45.504, 9.157]])],
        ["road.polyline[2]: repeats"],
    ),
    ("heading", [(("road", "heading_deg"), 400.0)], ["road.heading_deg"]),
    ("min speed above limit", [(("road", "min_speed_kmh"), 60.0)], ["road", "min_speed_kmh"]),
    ("bad road id", [(("road", "id"), "main road")], ["road.id"]),
    ("bad signal id", [(("signals", 0, "id"), "TL/1")], ["signals[0].id"]),
    ("duplicate signal", [(("signals", 1, "id"), "TL1")], ["signals: duplicate id"]),
    ("no vehicle", [(("vehicles",), [])], ["vehicles"]),
    ("vehicle past end", [(("vehicles", 0, "start_s_m"), 1500.0)], ["vehicles[0].start_s_m"]),
    (
        "duplicate vehicle",
        [(("vehicles",), [{"id": "a", "v0_kmh": 1}, {"id": "a", "v0_kmh": 2}])],
        ["vehicles: duplicate id"],
    ),
    ("NaN duration", [(("duration_s",), float("nan"))], ["duration_s"]),
    ("Infinity offset", [(("signals", 0, "offset_s"), float("inf"))], ["signals[0].offset_s"]),
    ("string length", [(("road", "length_m"), "long")], ["road.length_m"]),
    ("signals not a list", [(("signals",), {"TL1": 300})], ["signals"]),
    # several problems at once: each one is named
    (
        "two problems",
        [(("friction", 0, "mu"), 2.0), (("road", "length_m"), -1.0)],
        ["friction[0].mu", "road.length_m"],
    ),
]


@pytest.mark.parametrize("case", INVALID, ids=[c[0] for c in INVALID])
def test_invalid_scenarios_name_the_field(
    case: tuple[str, list[tuple[Path_, Any]], list[str]],
    tmp_path: Path,
    paper_data: dict[str, Any],
) -> None:
    _, edits, expected = case
    with pytest.raises(ScenarioError) as err:
        _load(tmp_path, _edit(paper_data, *edits))
    message = str(err.value)
    assert "scenario.json is not a valid scenario" in message
    for text in expected:
        assert text in message, f"{text!r} not in {message!r}"


@pytest.mark.parametrize("data", [[], "scenario", 42, None])
def test_json_that_is_not_an_object(tmp_path: Path, data: Any) -> None:
    with pytest.raises(ScenarioError, match="not a valid scenario"):
        _load(tmp_path, data)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("{ not json", "is not JSON: line 1 column 3"),
        ('{"name": "x",\n "road": }', "is not JSON: line 2 column 10"),
        ("", "is not JSON: line 1 column 1"),
        ("[" * 100_000, "nested too deeply"),
    ],
)
def test_bad_json(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=expected) as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "binary.json"
    path.write_bytes(b"\xff\xfe{\x00}")
    with pytest.raises(ScenarioError, match="is not UTF-8 text"):
        load_scenario(path)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.json"
    with pytest.raises(ScenarioError, match="cannot read scenario") as err:
        load_scenario(path)
    assert str(path) in str(err.value)
    assert "No such file" in str(err.value)


def test_a_directory_is_not_a_scenario(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path)


def test_scenario_error_is_a_value_error() -> None:
    assert issubclass(ScenarioError, ValueError)


def test_parse_scenario_names_its_source(paper_data: dict[str, Any]) -> None:
    assert parse_scenario(paper_data).name == "paper-corridor-4tl"
    with pytest.raises(ScenarioError, match=r"^upload\.json is not a valid scenario"):
        parse_scenario({}, "upload.json")
