"""`Shard`: N shards together own every vehicle id exactly once, the same in every process."""

import json
import os
import subprocess
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.advisory.sharding import Shard

IDS = st.text(
    alphabet=st.characters(categories=("L", "N"), include_characters="-_"), min_size=1, max_size=64
)


def owner(vehicle: str, count: int) -> int:
    return next(k for k in range(count) if Shard(k, count).owns(vehicle))


@given(vehicle=IDS, count=st.integers(1, 64))
def test_shards_cover_every_id_exactly_once(vehicle: str, count: int) -> None:
    owners = [k for k in range(count) if Shard(k, count).owns(vehicle)]
    assert len(owners) == 1


@given(vehicles=st.lists(IDS, min_size=1, max_size=50, unique=True), count=st.integers(1, 8))
def test_shards_partition_a_fleet(vehicles: list[str], count: int) -> None:
    """Exhaustive and exclusive: the shards' sets are disjoint and their union is the fleet."""
    served = [{v for v in vehicles if Shard(k, count).owns(v)} for k in range(count)]
    assert sum(len(s) for s in served) == len(vehicles)
    assert set().union(*served) == set(vehicles)


@given(vehicle=IDS, count=st.integers(1, 16))
def test_ownership_is_stable(vehicle: str, count: int) -> None:
    owner = [k for k in range(count) if Shard(k, count).owns(vehicle)]
    assert owner == [k for k in range(count) if Shard(k, count).owns(vehicle)]


def test_the_same_in_another_process_with_another_hash_seed() -> None:
    """CRC-32, not `hash()`: a process with a different PYTHONHASHSEED agrees on every id."""
    vehicles = [f"veh-{k}" for k in range(200)] + ["ego", "ÄÖÜ_ß", "x"]
    code = (
        "import json, sys\n"
        "from services.advisory.sharding import Shard\n"
        "ids = json.loads(sys.stdin.read())\n"
        "print(json.dumps({v: [k for k in range(5) if Shard(k, 5).owns(v)][0] for v in ids}))\n"
    )
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run(
        [sys.executable, "-c", code],
        input=json.dumps(vehicles),
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    theirs = json.loads(out.stdout)
    ours = {v: owner(v, 5) for v in vehicles}
    assert theirs == ours


def test_known_assignment() -> None:
    """crc32(b"ego") = 0x46EC5170, so "ego" is in shard 0 of 2 and shard 1 of 3 (a regression
    guard: changing the hash would move every vehicle between replicas)."""
    assert Shard(0, 2).owns("ego") and not Shard(1, 2).owns("ego")
    assert Shard(1, 3).owns("ego")


def test_spread_over_shards() -> None:
    """10,000 sequential ids spread evenly enough over 4 shards (deterministic)."""
    counts = [0] * 4
    for k in range(10_000):
        counts[owner(f"car{k}", 4)] += 1
    assert min(counts) > 2_200 and max(counts) < 2_800, counts


def test_single_shard_owns_everything() -> None:
    assert Shard().owns("anything") and str(Shard()) == "0/1"


@pytest.mark.parametrize(
    ("text", "expected"), [("0/2", Shard(0, 2)), ("3/4", Shard(3, 4)), (" 1 / 2 ", Shard(1, 2))]
)
def test_parse(text: str, expected: Shard) -> None:
    assert Shard.parse(text) == expected
    assert Shard.parse(str(expected)) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("2/2", "need 0 <= k < N"),
        ("0/0", "need 0 <= k < N"),
        ("1", "must look like k/N"),
        ("a/b", "must look like k/N"),
        ("-1/2", "must look like k/N"),
        ("1/2/3", "must look like k/N"),
        ("", "must look like k/N"),
    ],
)
def test_parse_refuses_with_a_clear_message(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Shard.parse(text)
