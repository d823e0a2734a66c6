"""The command tree: one module per command group, each a thin shell over the library."""

from __future__ import annotations

import click

from mavpost.cli.compare import compare
from mavpost.cli.demo_cmd import demo
from mavpost.cli.inspect import inspect
from mavpost.cli.plan import plan
from mavpost.cli.process import process
from mavpost.cli.report import report
from mavpost.cli.simulate import simulate


def register(root: click.Group) -> None:
    """Attach every command to the root group."""
    for cmd in (process, compare, report, plan, simulate, inspect, demo):
        root.add_command(cmd)
