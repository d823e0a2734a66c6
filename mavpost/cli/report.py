"""`mavpost report`: reports."""

from __future__ import annotations

import click

from mavpost.cli.common import not_built


@click.group()
def report() -> None:
    """Write reports."""


@report.command("html")
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-o", "--output", type=click.Path(), required=True, help="Report file (.html).")
def report_html(paths: tuple[str, ...], output: str) -> None:
    """A self-contained HTML report of solutions and comparisons."""
    raise not_built("report html")
