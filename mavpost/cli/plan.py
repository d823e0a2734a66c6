"""`mavpost plan`: sense-and-avoid path planning."""

from __future__ import annotations

import click

from mavpost.cli.common import not_built


@click.group()
def plan() -> None:
    """Sense-and-avoid path planning."""


@plan.command("replay")
@click.argument("log", type=click.Path(exists=True))
@click.option(
    "--planner",
    type=click.Choice(["apf", "rrt", "rrt-goal", "rrt-bi", "rrt-kino"]),
    default="rrt-goal",
    show_default=True,
)
def plan_replay(log: str, planner: str) -> None:
    """Replay a path planner over the laser scans logged in flight."""
    raise not_built("plan replay")
