"""`mavpost compare`: solutions against a reference navigation system."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click

from mavpost.errors import ConfigError, DataError
from mavpost.fileio import atomic_output, check_output_file, jsonable

BORESIGHT_HELP = ("Boresight between the reference IMU and the body: 'estimate' (a constant "
                  "rotation, reported), 'none', or roll,pitch,yaw in degrees.  An estimate "
                  "is relative to the solution's attitude axes: for a MEMS IMU its gyros' "
                  "sensing axes, not its case, and it takes in any constant attitude error "
                  "of the solution.  Several solutions share one estimate, made against "
                  "the one with the smallest attitude 1σ.")


def parse_boresight(text: str) -> str | tuple[float, float, float]:
    """``estimate``, ``none`` or ``R,P,Y`` (degrees) → the AlignConfig value (rad)."""
    t = text.strip().lower()
    if t in ("estimate", "none"):
        return t
    return tuple(math.radians(v) for v in parse_vector(text, "--boresight"))  # type: ignore[return-value]


def parse_vector(text: str, option: str) -> tuple[float, float, float]:
    """``x,y,z`` → three floats, or a ConfigError naming the option."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"{option} {text!r}: give three numbers separated by commas, "
                          "e.g. 0.1,-0.1,0.3")
    return (v[0], v[1], v[2])


def parse_time_offset(text: str) -> str | float:
    """``none``, ``estimate`` or seconds."""
    t = text.strip().lower()
    if t in ("none", "estimate"):
        return t
    try:
        v = float(t)
    except ValueError:
        raise ConfigError(f"--time-offset {text!r}: use none, estimate or a number of "
                          "seconds") from None
    if not math.isfinite(v):
        raise ConfigError(f"--time-offset {text!r}: not a finite number of seconds")
    return v


def alignment_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """The options of how solutions are aligned to the reference (shared by commands)."""
    opts = [
        click.option("--boresight", default="none", show_default=True, help=BORESIGHT_HELP),
        click.option("--time-offset", "time_offset", default="none", show_default=True,
                     help="Constant offset of the solution's time tags: none, estimate, or "
                     "seconds (the solution late by that much)."),
        click.option("--reference-time", "ref_time", type=click.Choice(["gps", "utc"]),
                     default="gps", show_default=True,
                     help="Time scale of the reference's stamps (readers of RTKLIB .pos "
                     "already convert UTC)."),
        click.option("--lever-arm", "lever_arm", default=None, metavar="X,Y,Z",
                     help="IMU-to-antenna lever arm in the body frame, m (for solutions of "
                     "the antenna); default: from --log."),
        click.option("--reference-lever-arm", "ref_lever_arm", default="0,0,0",
                     show_default=True, metavar="X,Y,Z|antenna",
                     help="IMU-to-reference-point lever arm in the body frame, m, or "
                     "'antenna' for a reference that tracks the antenna (RTK)."),
        click.option("--max-gap", "max_gap_s", type=float, default=0.25, show_default=True,
                     help="Reference samples further apart (s) are not interpolated."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def make_align_config(boresight: str, time_offset: str, ref_time: str, lever_arm: str | None,
                      ref_lever_arm: str, max_gap_s: float,
                      log_lever_arm: tuple[float, float, float] | None) -> Any:
    """The AlignConfig of the command-line options."""
    from mavpost.evaluate.align import AlignConfig

    la = parse_vector(lever_arm, "--lever-arm") if lever_arm else log_lever_arm
    rla: tuple[float, float, float] | str = (
        "antenna" if ref_lever_arm.strip().lower() == "antenna"
        else parse_vector(ref_lever_arm, "--reference-lever-arm"))
    return AlignConfig(boresight=parse_boresight(boresight),
                       time_offset=parse_time_offset(time_offset), ref_time_scale=ref_time,
                       max_gap_s=max_gap_s, antenna_lever_arm_b_m=la, ref_lever_arm_b_m=rla)


def load_solutions(paths: Sequence[str], names: Sequence[str]) -> tuple[list[Any], list[str]]:
    """The solutions in the files and their names (``--name`` in order, else the file's
    stem; a file with several solutions adds each, named stem:key)."""
    from mavpost.evaluate.reference import solutions_in

    sols, labels = [], []
    for p in paths:
        found = solutions_in(p)
        for key, sol in found.items():
            sols.append(sol)
            labels.append(Path(p).stem if len(found) == 1 else f"{Path(p).stem}:{key}")
    if names:
        if len(names) != len(sols):
            raise ConfigError(f"{len(names)} --name given for {len(sols)} solutions: give one "
                              "per solution, in order")
        labels = list(names)
    if len(set(labels)) != len(labels):
        raise ConfigError(f"two solutions have the same name ({', '.join(labels)}): tell them "
                          "apart with --name")
    return sols, labels


def log_lever_arm(log_paths: Sequence[str]) -> tuple[Any, tuple[float, float, float] | None]:
    """The log of ``--log`` (or None) and its IMU-to-antenna lever arm."""
    if not log_paths:
        return None, None
    from mavpost.formats.registry import open_log

    log = open_log(list(log_paths))
    return log, log.meta.lever_arm_ba_b_m


@click.group()
def compare() -> None:
    """Compare solutions against a reference navigation system."""


@compare.command("reference")
@click.argument("solutions", nargs=-1, required=True, type=click.Path(exists=True,
                                                                      dir_okay=False))
@click.option("--reference", "reference", required=True, type=click.Path(exists=True,
                                                                         dir_okay=False),
              help="The reference solution (solution CSV, MCAP, RTKLIB .pos).")
@alignment_options
@click.option("--log", "logs", multiple=True, type=click.Path(exists=True),
              help="The flight's log, for the lever arm (may be repeated).")
@click.option("--name", "names", multiple=True,
              help="Name of a solution in the table and JSON (once per solution, in order).")
@click.option("--json", "json_out", type=click.Path(), default=None,
              help="Write the statistics as JSON to this file.")
def compare_reference(solutions: tuple[str, ...], reference: str, boresight: str,
                      time_offset: str, ref_time: str, lever_arm: str | None,
                      ref_lever_arm: str, max_gap_s: float, logs: tuple[str, ...],
                      names: tuple[str, ...], json_out: str | None) -> None:
    """Attitude, position and velocity errors of each SOLUTION against the reference.

    Prints a table like Table 1 of the source paper (attitude error 1σ per axis, one
    column per solution; then position and velocity) and, with --json, writes every
    statistic (mean, 1σ, RMS, max, percentiles, per flight phase, NEES).
    """
    from mavpost.evaluate.compare import compare as run_compare
    from mavpost.evaluate.compare import comparison_json, format_table1
    from mavpost.evaluate.reference import read_reference

    out = (check_output_file(json_out, what="--json", inputs=[*solutions, reference, *logs])
           if json_out else None)
    _, la = log_lever_arm(logs)
    cfg = make_align_config(boresight, time_offset, ref_time, lever_arm, ref_lever_arm,
                            max_gap_s, la)
    sols, labels = load_solutions(solutions, names)
    ref = read_reference(reference)
    if len(ref) == 0:
        raise DataError(f"{reference}: the reference holds no sample")
    comp = run_compare(sols, ref, cfg)
    click.echo(f"reference: {Path(reference).name} ({len(ref)} samples, "
               f"{'with' if comp.reference_has_attitude else 'without'} attitude)")
    click.echo(format_table1(comp, labels))
    if out is not None:
        doc = comparison_json(comp, labels)
        with atomic_output(out) as tmp:
            tmp.write_text(json.dumps(jsonable(doc, "comparison"), indent=1) + "\n")
        click.echo(f"wrote {out}")
