"""Writing a filter result: the solution (CSV or MCAP) and its measurement records.

``SOLUTION.csv`` is the project's solution CSV (:mod:`mavpost.formats.solution_csv`),
``SOLUTION.mcap`` an MCAP file with the solution on ``/solutions/<filter>``.  Beside
either, ``SOLUTION.measurements.csv`` holds one row per epoch, satellite and
measurement kind (used or rejected and why, slip flag, innovation and its variance).
Every file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

from pathlib import Path

from mavpost.errors import ConfigError
from mavpost.formats.csvtext import write_csv
from mavpost.fusion.filter import FilterResult

SUFFIXES = (".csv", ".mcap")


def measurements_path(path: str | Path) -> Path:
    """The measurement-record file beside a solution file."""
    p = Path(path)
    return p.with_name(p.stem + ".measurements.csv")


def check_output_path(path: str | Path) -> Path:
    """The solution path, or ConfigError when its suffix is neither .csv nor .mcap."""
    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise ConfigError(f"{p}: the solution file must end in .csv or .mcap")
    return p


def write_result(path: str | Path, result: FilterResult) -> tuple[Path, Path]:
    """Write the solution and the measurement records; returns both paths."""
    p = check_output_path(path)
    mp = measurements_path(p)
    write_csv(mp, result.measurements)
    if p.suffix.lower() == ".csv":
        from mavpost.formats.solution_csv import write_solution_csv

        write_solution_csv(p, result.solution)
    else:
        from mavpost.formats.mcap import write_mcap
        from mavpost.log import FlightLog

        write_mcap(p, FlightLog(), {result.solution.name: result.solution})
    return p, mp
