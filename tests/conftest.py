"""Fixtures shared by every test: the paper's scenario, shipped inside the repository."""

from pathlib import Path

import pytest

from scenarios import PAPER_CORRIDOR
from services.contract.scenario import Scenario, load_scenario


@pytest.fixture(scope="session")
def paper_scenario_path() -> Path:
    """Path of `scenarios/paper-corridor-4tl.json` (the seed paper's test road)."""
    return PAPER_CORRIDOR


@pytest.fixture(scope="session")
def paper_scenario() -> Scenario:
    """The paper's test road, validated."""
    return load_scenario(PAPER_CORRIDOR)
