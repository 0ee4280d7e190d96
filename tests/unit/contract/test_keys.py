"""Key expressions (KEYSPACE.md): every pattern builds, wildcards and parses; bad ids raise."""

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

from services.contract import Id, InvalidIdError, check_id, keys
from services.contract.keys import ALL_PATTERNS, KeyPattern

# The key space as KEYSPACE.md writes it; the code must implement exactly these templates.
KEYSPACE_MD = {
    "tla/{site}/ingest/spat/{signal}": "SpatUpdate",
    "tla/{site}/ingest/limit/{road}": "SpeedLimitUpdate",
    "tla/{site}/map/road/{road}": "Road",
    "tla/{site}/map/signal/{signal}": "SignalState",
    "tla/{site}/map/friction/{road}": "FrictionProfile",
    "tla/{site}/vehicle/{vehicle}/can": "CanSample",
    "tla/{site}/vehicle/{vehicle}/gps": "GpsSample",
    "tla/{site}/vehicle/{vehicle}/tyre": "TyreSample",
    "tla/{site}/vehicle/{vehicle}/advisory": "Advisory",
    "tla/{site}/alive/{service}/{instance}": None,
    "tla/{site}/alive/vehicle/{vehicle}": None,
}

BAD_IDS = [
    "",
    "a/b",
    "/",
    "*",
    "**",
    "a*",
    "$",
    "a$b",
    "#",
    "a#",
    "?",
    "a?",
    "@",
    "a@b",
    " ",
    "a b",
    "a\tb",
    "a\n",
    "\nb",
    " a",
    "a\u00a0b",
    "é",
    "x" * 129,
]
GOOD_IDS = ["a", "ego", "TL1", "corridor", "v-2_b", "0", "-", "_", "x" * 128]

ID_RE = r"\A[A-Za-z0-9_-]{1,40}\Z"


class _HasId(BaseModel):
    value: Id


def _ids_for(pattern: KeyPattern, value: str = "x1") -> dict[str, str]:
    ids = dict.fromkeys(pattern.placeholders, value)
    if "service" in ids:
        ids["service"] = "activemap"  # `alive/vehicle/..` is the vehicle's own pattern
    return ids


@pytest.mark.parametrize("pattern", ALL_PATTERNS, ids=lambda p: p.name)
def test_every_pattern_builds_wildcards_and_parses(pattern: KeyPattern) -> None:
    ids = _ids_for(pattern)
    key = pattern.key(**ids)
    expected = pattern.template
    for name, value in ids.items():
        expected = expected.replace("{" + name + "}", value)
    assert key == expected
    assert not set("{}*$#?@ ") & set(key)
    assert pattern.parse(key) == ids
    assert pattern.matches(key)
    assert keys.pattern_of(key) is pattern

    everything = pattern.wildcard()
    assert everything == re.sub(r"\{[a-z]+\}", "*", pattern.template)
    one_site = pattern.wildcard(site="demo")
    assert one_site.startswith("tla/demo/")
    assert one_site.count("*") == len(pattern.placeholders) - 1
    assert pattern.wildcard(**ids) == key


def test_patterns_are_the_keyspace_of_keyspace_md() -> None:
    assert {p.template: p.payload for p in ALL_PATTERNS if p is not keys.STATS} == KEYSPACE_MD
    assert keys.STATS.template == "tla/{site}/stats/{service}/{instance}"
    assert keys.STATS.payload == "ServiceStats"
    assert len({p.name for p in ALL_PATTERNS}) == len(ALL_PATTERNS)
    for pattern in ALL_PATTERNS:
        assert pattern.writers and pattern.readers and pattern.description
        assert pattern.placeholders[0] == "site"


def test_doc_examples() -> None:
    assert keys.VEHICLE_GPS.key(site="demo", vehicle="ego") == "tla/demo/vehicle/ego/gps"
    assert keys.VEHICLE_GPS.wildcard(site="demo") == "tla/demo/vehicle/*/gps"
    assert keys.SPAT_INGEST.wildcard(site="demo") == "tla/demo/ingest/spat/*"
    assert keys.VEHICLE_TYRE.wildcard(site="s1") == "tla/s1/vehicle/*/tyre"
    assert keys.MAP_SIGNAL.key(site="demo", signal="TL3") == "tla/demo/map/signal/TL3"
    assert keys.ALIVE_SERVICE.key(site="demo", service="activemap", instance="i-1") == (
        "tla/demo/alive/activemap/i-1"
    )


def test_site_wide_expressions() -> None:
    assert keys.site_root("demo") == "tla/demo/**"
    assert keys.map_all("demo") == "tla/demo/map/**"
    assert keys.alive_all("s-2") == "tla/s-2/alive/**"
    assert keys.stats_all("demo") == "tla/demo/stats/**"


@pytest.mark.parametrize("bad", BAD_IDS, ids=repr)
def test_site_wide_expressions_refuse_bad_sites(bad: str) -> None:
    for build in (keys.site_root, keys.map_all, keys.alive_all, keys.stats_all):
        with pytest.raises(InvalidIdError):
            build(bad)


@pytest.mark.parametrize("bad", BAD_IDS, ids=repr)
@pytest.mark.parametrize("pattern", ALL_PATTERNS, ids=lambda p: p.name)
def test_bad_ids_raise_everywhere(pattern: KeyPattern, bad: str) -> None:
    for placeholder in pattern.placeholders:
        ids = _ids_for(pattern)
        ids[placeholder] = bad
        with pytest.raises(InvalidIdError) as err:
            pattern.key(**ids)
        assert placeholder in str(err.value)
        with pytest.raises(InvalidIdError):
            pattern.wildcard(**{placeholder: bad})
        if "/" not in bad:
            good_key = pattern.key(**_ids_for(pattern))
            chunks = good_key.split("/")
            chunks[pattern.template.split("/").index("{" + placeholder + "}")] = bad
            with pytest.raises(InvalidIdError):
                pattern.parse("/".join(chunks))
            assert not pattern.matches("/".join(chunks))


@pytest.mark.parametrize("good", GOOD_IDS)
def test_good_ids_pass(good: str) -> None:
    assert check_id(good) == good
    assert keys.VEHICLE_CAN.parse(keys.VEHICLE_CAN.key(site="demo", vehicle=good)) == {
        "site": "demo",
        "vehicle": good,
    }


def test_invalid_id_error_is_a_value_error_naming_the_id() -> None:
    assert issubclass(InvalidIdError, ValueError)
    with pytest.raises(InvalidIdError, match="vehicle id 'a b'"):
        keys.VEHICLE_GPS.key(site="demo", vehicle="a b")
    with pytest.raises(InvalidIdError, match="must be a string"):
        check_id(42)  # type: ignore[arg-type]


def test_missing_or_unknown_ids_raise_type_error() -> None:
    with pytest.raises(TypeError, match="expected ids"):
        keys.VEHICLE_GPS.key(site="demo")
    with pytest.raises(TypeError, match="expected ids"):
        keys.VEHICLE_GPS.key(site="demo", vehicle="ego", signal="TL1")
    with pytest.raises(TypeError, match="unknown ids"):
        keys.VEHICLE_GPS.wildcard(road="corridor")


@pytest.mark.parametrize(
    "key",
    [
        "tla/demo/vehicle/ego/gps/extra",
        "tla/demo/vehicle/ego",
        "tla/demo/vehicle/*/gps",
        "tla/demo/vehicle/**",
        "other/demo/vehicle/ego/gps",
        "tla/demo/vehicles/ego/gps",
        "tla/demo/vehicle/ego/GPS",
        "tla//vehicle/ego/gps",
        "tla/demo/vehicle/ego/gps/",
        "",
    ],
)
def test_foreign_keys_do_not_parse(key: str) -> None:
    with pytest.raises(InvalidIdError):
        keys.VEHICLE_GPS.parse(key)
    assert not keys.VEHICLE_GPS.matches(key)


@pytest.mark.parametrize(
    "key", ["tla/demo/unknown/x", "tla/demo", "tla/demo/map/lane/x", "tla/demo/map/**", "x"]
)
def test_pattern_of_unknown_keys_is_none(key: str) -> None:
    assert keys.pattern_of(key) is None


def test_pattern_of_prefers_vehicle_liveliness() -> None:
    assert keys.pattern_of("tla/demo/alive/vehicle/ego") is keys.ALIVE_VEHICLE
    assert keys.pattern_of("tla/demo/alive/advisory/a1") is keys.ALIVE_SERVICE
    assert keys.pattern_of("tla/demo/stats/advisory/a1") is keys.STATS


@settings(max_examples=150, deadline=None)
@given(
    pattern=st.sampled_from(ALL_PATTERNS),
    site=st.from_regex(ID_RE),
    other=st.from_regex(ID_RE),
)
def test_keys_round_trip(pattern: KeyPattern, site: str, other: str) -> None:
    ids = {p: (site if p == "site" else other) for p in pattern.placeholders}
    if pattern is keys.ALIVE_SERVICE and ids["service"] == "vehicle":
        ids["service"] = "vehicle2"
    key = pattern.key(**ids)
    assert pattern.parse(key) == ids
    assert keys.pattern_of(key) is pattern


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=12))
def test_check_id_and_the_id_field_agree(text: str) -> None:
    """`check_id` (keys) and the pydantic `Id` type (payloads) accept exactly the same ids."""
    try:
        check_id(text)
        key_ok = True
    except InvalidIdError:
        key_ok = False
    try:
        _HasId(value=text)
        field_ok = True
    except ValidationError:
        field_ok = False
    assert key_ok == field_ok
    assert key_ok == bool(re.fullmatch(r"[A-Za-z0-9_-]+", text))


@settings(max_examples=150, deadline=None)
@given(
    prefix=st.text(max_size=5),
    bad=st.sampled_from(list("/*$#?@ \t\n\r\x0b\x0c")),
    suffix=st.text(max_size=5),
)
def test_any_id_with_a_reserved_character_raises(prefix: str, bad: str, suffix: str) -> None:
    with pytest.raises(InvalidIdError):
        keys.MAP_ROAD.key(site="demo", road=prefix + bad + suffix)


def test_vehicle_all_matches_every_vehicle_topic() -> None:
    import zenoh  # noqa: PLC0415

    from services.contract import keys  # noqa: PLC0415

    expr = zenoh.KeyExpr(keys.vehicle_all("demo"))
    for pattern in (keys.VEHICLE_GPS, keys.VEHICLE_CAN, keys.VEHICLE_TYRE, keys.VEHICLE_ADVISORY):
        assert expr.intersects(zenoh.KeyExpr(pattern.key(site="demo", vehicle="v1")))
    assert not expr.intersects(zenoh.KeyExpr(keys.MAP_ROAD.key(site="demo", road="r")))
