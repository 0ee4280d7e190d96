"""The map keys (`tla/{site}/map/road|signal|friction/{id}`): a get returns the whole current
map, schema-valid, each on its own concrete key; a get on a part returns only that part."""

import zenoh

from services.contract import Road, keys

from .checks import get_all, schema_valid
from .live import Target

MAP_MODELS = {
    keys.MAP_ROAD: "Road",
    keys.MAP_SIGNAL: "SignalState",
    keys.MAP_FRICTION: "FrictionProfile",
}


def test_map_get_returns_every_map_key_schema_valid(
    target: Target, operator: zenoh.Session
) -> None:
    replies = get_all(operator, keys.map_all(target.site))
    by_pattern: dict[str, list[dict[str, object]]] = {p.name: [] for p in MAP_MODELS}
    for item in replies:
        pattern = keys.pattern_of(item.key)
        assert pattern in MAP_MODELS, f"{item.key} is not a map key"
        doc = schema_valid(MAP_MODELS[pattern], item)
        ids = pattern.parse(item.key)
        id_field = next(iter(set(ids) - {"site"}))
        assert doc[f"{id_field}_id"] == ids[id_field], f"{item.key}: payload id differs"
        by_pattern[pattern.name].append(doc)
    assert len({r.key for r in replies}) == len(replies), "a key answered twice"
    roads = by_pattern[keys.MAP_ROAD.name]
    assert roads, "no road in the map"
    signal_ids = {str(s["signal_id"]) for s in by_pattern[keys.MAP_SIGNAL.name]}
    for road_doc in roads:
        road = Road.model_validate(road_doc)
        assert {s.signal_id for s in road.signals} <= signal_ids, "a road's signal has no state"
        frictions = [f for f in by_pattern[keys.MAP_FRICTION.name] if f["road_id"] == road.road_id]
        assert len(frictions) == 1, f"road {road.road_id}: {len(frictions)} friction profiles"


def test_get_on_part_of_the_map_returns_only_that_part(
    target: Target, operator: zenoh.Session, site_map: tuple[Road, dict[str, object]]
) -> None:
    road, signals = site_map
    signal_keys = {r.key for r in get_all(operator, keys.MAP_SIGNAL.wildcard(site=target.site))}
    assert signal_keys and all(keys.MAP_SIGNAL.matches(k) for k in signal_keys)
    assert {keys.MAP_SIGNAL.key(site=target.site, signal=s) for s in signals} <= signal_keys
    one = keys.MAP_ROAD.key(site=target.site, road=road.road_id)
    replies = get_all(operator, one)
    assert [r.key for r in replies] == [one]
    assert Road.model_validate(schema_valid("Road", replies[0])).road_id == road.road_id
