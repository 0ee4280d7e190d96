"""SQLite persistence of the active map (WAL journal): static roads, friction cells, and the
current dynamic speed limits, so that they survive a restart.

- `road`: the static `Road` of each road as loaded from the scenario (JSON). When a road's
  static data differs from what is stored (the map was edited), its friction cells and speed
  limits are deleted: they were measured on another road.
- `friction_cell`: the sufficient statistics (W, M, t_ref) of each cell, keyed by road, cell
  size and cell index, so a run with another `cell_m` does not mix with them.
- `speed_limit`: the current `SpeedLimitUpdate` of each road (JSON).

SPaT is not stored: a signal starts stale after a restart until a controller speaks again.
`":memory:"` gives a store that lives only as long as the process.
"""

import logging
import sqlite3
from collections.abc import Iterable, Mapping
from pathlib import Path

import platformdirs
from pydantic import ValidationError

from services.activemap.friction import CellStats
from services.contract import Road, SpeedLimitUpdate

log = logging.getLogger(__name__)

SCHEMA_VERSION = 1
MEMORY = ":memory:"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS road (road_id TEXT PRIMARY KEY, json TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS friction_cell (
    road_id TEXT NOT NULL,
    cell_m REAL NOT NULL,
    cell INTEGER NOT NULL,
    weight REAL NOT NULL,
    weighted_mu REAL NOT NULL,
    t_ref REAL NOT NULL,
    PRIMARY KEY (road_id, cell_m, cell)
);
CREATE TABLE IF NOT EXISTS speed_limit (road_id TEXT PRIMARY KEY, json TEXT NOT NULL);
"""


class StoreError(RuntimeError):
    """The database cannot be opened or used; the message names the file."""


def default_db_path(site: str) -> Path:
    """`<user data dir>/tla-edge/activemap-<site>.db` (platformdirs)."""
    return Path(platformdirs.user_data_dir("tla-edge")) / f"activemap-{site}.db"


class MapStore:
    """The active map's database. Use from one thread at a time."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        try:
            if self.path != MEMORY:
                Path(self.path).parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            with self._db:
                self._db.executescript(_SCHEMA)
                row = self._db.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
                if row is None:
                    self._db.execute(
                        "INSERT INTO meta VALUES ('schema', ?)", (str(SCHEMA_VERSION),)
                    )
                elif row[0] != str(SCHEMA_VERSION):
                    raise StoreError(
                        f"database {self.path} has schema version {row[0]}, "
                        f"this version needs {SCHEMA_VERSION}"
                    )
        except (sqlite3.Error, OSError) as exc:
            raise StoreError(f"cannot use database {self.path}: {exc}") from exc

    @property
    def journal_mode(self) -> str:
        """The SQLite journal mode in use (`wal` for a file)."""
        return str(self._db.execute("PRAGMA journal_mode").fetchone()[0])

    def save_roads(self, roads: Iterable[Road]) -> list[str]:
        """Store the static roads; return the ids of those whose stored data differed (their
        friction cells and speed limits were deleted)."""
        changed: list[str] = []
        with self._db:
            for road in roads:
                text = road.model_dump_json()
                row = self._db.execute(
                    "SELECT json FROM road WHERE road_id=?", (road.road_id,)
                ).fetchone()
                if row is not None and row[0] == text:
                    continue
                if row is not None:
                    changed.append(road.road_id)
                    self._db.execute("DELETE FROM friction_cell WHERE road_id=?", (road.road_id,))
                    self._db.execute("DELETE FROM speed_limit WHERE road_id=?", (road.road_id,))
                self._db.execute("INSERT OR REPLACE INTO road VALUES (?, ?)", (road.road_id, text))
        return changed

    def roads(self) -> dict[str, Road]:
        """The stored static roads, by id."""
        rows = self._db.execute("SELECT road_id, json FROM road").fetchall()
        return {rid: Road.model_validate_json(text) for rid, text in rows}

    def save_cells(self, cells: Mapping[tuple[str, int], CellStats], cell_m: float) -> None:
        """Store (replace) friction cells of size `cell_m`."""
        if not cells:
            return
        with self._db:
            self._db.executemany(
                "INSERT OR REPLACE INTO friction_cell VALUES (?, ?, ?, ?, ?, ?)",
                [
                    (road, cell_m, cell, s.weight, s.weighted_mu, s.t_ref)
                    for (road, cell), s in cells.items()
                ],
            )

    def load_cells(self, cell_m: float) -> dict[tuple[str, int], CellStats]:
        """The stored friction cells of size `cell_m`."""
        rows = self._db.execute(
            "SELECT road_id, cell, weight, weighted_mu, t_ref FROM friction_cell WHERE cell_m=?",
            (cell_m,),
        ).fetchall()
        return {(road, int(cell)): CellStats(w, m, t) for road, cell, w, m, t in rows}

    def save_limit(self, update: SpeedLimitUpdate) -> None:
        """Store the current speed-limit update of its road."""
        with self._db:
            self._db.execute(
                "INSERT OR REPLACE INTO speed_limit VALUES (?, ?)",
                (update.road_id, update.model_dump_json()),
            )

    def load_limits(self) -> list[SpeedLimitUpdate]:
        """The stored speed-limit updates (unreadable rows are skipped and logged)."""
        out: list[SpeedLimitUpdate] = []
        for road_id, text in self._db.execute("SELECT road_id, json FROM speed_limit"):
            try:
                out.append(SpeedLimitUpdate.model_validate_json(text))
            except ValidationError as exc:
                log.warning("skipping the stored speed limits of %s: %s", road_id, exc)
        return out

    def close(self) -> None:
        """Close the database (the WAL is checkpointed by SQLite)."""
        self._db.close()
