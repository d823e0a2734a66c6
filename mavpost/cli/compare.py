"""`mavpost compare`: solutions against a reference navigation system."""

from __future__ import annotations

import click

from mavpost.cli.common import not_built


@click.group()
def compare() -> None:
    """Compare a solution against a reference navigation system."""


@compare.command("reference")
@click.argument("solution", type=click.Path(exists=True))
@click.argument("reference", type=click.Path(exists=True))
def compare_reference(solution: str, reference: str) -> None:
    """Attitude, position and velocity errors of SOLUTION against REFERENCE."""
    raise not_built("compare reference")
