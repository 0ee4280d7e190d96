"""SQLite persistence of the active map (services.activemap.store)."""

import sqlite3
from pathlib import Path

import pytest

from services.activemap.friction import CellStats
from services.activemap.store import MEMORY, MapStore, StoreError, default_db_path
from services.contract import SpeedLimitUpdate, SpeedLimitZone
from services.contract.scenario import Scenario
from services.geometry import road_from_scenario


def test_file_store_uses_wal_and_survives_reopening(
    tmp_path: Path, paper_scenario: Scenario
) -> None:
    road = road_from_scenario(paper_scenario)
    path = tmp_path / "sub" / "map.db"
    store = MapStore(path)
    assert store.journal_mode == "wal"
    assert store.save_roads([road]) == []
    store.save_cells({("corridor", 50): CellStats(4.5, 1.35, 104.0)}, cell_m=10.0)
    store.save_cells({("corridor", 10): CellStats(1.0, 0.2, 7.0)}, cell_m=5.0)
    limit = SpeedLimitUpdate(
        road_id="corridor",
        timestamp=3.0,
        zones=[SpeedLimitZone(from_m=0.0, to_m=100.0, limit_mps=5.0)],
    )
    store.save_limit(limit)
    store.close()

    again = MapStore(path)
    assert again.roads() == {"corridor": road}
    assert again.save_roads([road]) == []  # unchanged: nothing dropped
    assert again.load_cells(10.0) == {("corridor", 50): CellStats(4.5, 1.35, 104.0)}
    assert again.load_cells(5.0) == {("corridor", 10): CellStats(1.0, 0.2, 7.0)}
    assert again.load_limits() == [limit]
    again.close()


def test_changed_road_drops_its_measurements(tmp_path: Path, paper_scenario: Scenario) -> None:
    road = road_from_scenario(paper_scenario)
    store = MapStore(tmp_path / "map.db")
    store.save_roads([road])
    store.save_cells({("corridor", 1): CellStats(1.0, 0.5, 1.0)}, cell_m=10.0)
    store.save_limit(SpeedLimitUpdate(road_id="corridor", timestamp=1.0, zones=[]))
    longer = road.model_copy(update={"length_m": 1600.0})
    assert store.save_roads([longer]) == ["corridor"]
    assert store.load_cells(10.0) == {}
    assert store.load_limits() == []
    assert store.roads()["corridor"].length_m == 1600.0


def test_memory_store_works_without_a_file(paper_scenario: Scenario) -> None:
    store = MapStore(MEMORY)
    store.save_roads([road_from_scenario(paper_scenario)])
    store.save_cells({("corridor", 2): CellStats(1.0, 0.5, 1.0)}, cell_m=10.0)
    assert store.load_cells(10.0) == {("corridor", 2): CellStats(1.0, 0.5, 1.0)}


def test_unusable_files_are_refused_with_their_name(tmp_path: Path) -> None:
    not_db = tmp_path / "notes.txt"
    not_db.write_bytes(b"this is not a database, just some text " * 50)
    with pytest.raises(StoreError, match=r"notes\.txt"):
        MapStore(not_db)
    with pytest.raises(StoreError, match="cannot use database"):
        MapStore(tmp_path)  # a directory
    future = tmp_path / "future.db"
    db = sqlite3.connect(future)
    db.executescript("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT); ")
    db.execute("INSERT INTO meta VALUES ('schema', '99')")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match="schema version 99"):
        MapStore(future)


def test_default_path_is_under_the_user_data_dir(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_db_path("demo") == tmp_path / "tla-edge" / "activemap-demo.db"
