"""`tla schema --out DIR`: write the JSON Schemas and the AsyncAPI document of the key space."""

from pathlib import Path

import click

from services.contract.asyncapi import write_contract


@click.command()
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Directory to write schemas/*.schema.json and asyncapi.yaml into.",
)
def schema(out: Path) -> None:
    """Write one JSON Schema per payload model and an AsyncAPI 3.0 document."""
    for path in write_contract(out):
        click.echo(str(path))
