"""Every command and benchmark the issues and the README name is registered and loads."""

import pytest
from click.testing import CliRunner

from services.cli import cli

CONTRACT_COMMANDS = [
    ["schema"],
    ["activemap"],
    ["advisory"],
    ["advise"],
    ["scenario", "run"],
    ["simulate"],
    ["demo"],
    ["hmi"],
    ["status"],
    ["health"],
    ["bench", "mtla"],
    ["bench", "nmpc"],
    ["bench", "e2e"],
]


@pytest.mark.parametrize("words", CONTRACT_COMMANDS, ids=" ".join)
def test_command_is_registered_and_loads(words: list[str]) -> None:
    result = CliRunner().invoke(cli, [*words, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage:" in result.output
