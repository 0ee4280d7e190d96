"""Scenario files shipped with tla-edge (format: docs/scenarios.md).

`paper-corridor-4tl.json` is the seed paper's test road: 1500 m, four fixed-time lights on a 75 s
cycle, the ego vehicle entering at 40 km/h.
"""

from pathlib import Path

SCENARIO_DIR = Path(__file__).resolve().parent
PAPER_CORRIDOR = SCENARIO_DIR / "paper-corridor-4tl.json"

__all__ = ["PAPER_CORRIDOR", "SCENARIO_DIR"]
