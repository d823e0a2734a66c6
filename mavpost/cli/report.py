"""`mavpost report`: reports."""

from __future__ import annotations

from pathlib import Path

import click

from mavpost.cli.compare import (
    alignment_options,
    load_solutions,
    log_lever_arm,
    make_align_config,
)


@click.group()
def report() -> None:
    """Write reports."""


@report.command("html")
@click.argument("solutions", nargs=-1, required=True, type=click.Path(exists=True,
                                                                      dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True,
              help="Report file (.html).")
@click.option("--reference", "reference", type=click.Path(exists=True, dir_okay=False),
              default=None, help="A reference solution to compare with.")
@click.option("--log", "logs", multiple=True, type=click.Path(exists=True),
              help="The flight's log files (GNSS observations and navigation data, "
              "metadata); may be repeated.")
@alignment_options
@click.option("--name", "names", multiple=True,
              help="Name of a solution (once per solution, in order).")
@click.option("--plan-replay", "replays", multiple=True,
              type=click.Path(exists=True, dir_okay=False),
              help="A planner replay to include: the JSON of 'mavpost plan replay --json' "
              "(may be repeated).")
@click.option("--title", default="mavpost report", show_default=True, help="Page title.")
def report_html(solutions: tuple[str, ...], output: str, reference: str | None,
                logs: tuple[str, ...], boresight: str, time_offset: str, ref_time: str,
                lever_arm: str | None, ref_lever_arm: str, max_gap_s: float,
                names: tuple[str, ...], replays: tuple[str, ...], title: str) -> None:
    """A self-contained HTML report of SOLUTION files (one file, figures embedded, opens
    offline): summary and configuration, the comparison with the reference (Table 1 and
    Figures 4–6 of the source paper), position and velocity errors, ground track, sky
    plot and measurement use, innovations (from a filter's SOLUTION.measurements.csv beside
    its solution), estimated biases, planner replays (--plan-replay).  Sections whose data
    the inputs lack say so."""
    import pandas as pd

    from mavpost.evaluate.reference import read_reference
    from mavpost.fileio import check_output_file
    from mavpost.fusion.output import measurements_path
    from mavpost.reports.assemble import report_inputs
    from mavpost.reports.html import write_html
    from mavpost.reports.replays import read_replay_json

    out = check_output_file(output, what="-o", inputs=[*solutions, *logs, *replays,
                                                       *([reference] if reference else [])])
    plans = [read_replay_json(p) for p in replays]
    by_name = {}
    for rep in plans:
        key, k = rep.name, 2
        while key in by_name:
            key, k = f"{rep.name} ({k})", k + 1
        by_name[key] = rep
    log, la = log_lever_arm(logs)
    cfg = make_align_config(boresight, time_offset, ref_time, lever_arm, ref_lever_arm,
                            max_gap_s, la)
    sols, labels = load_solutions(solutions, names)
    measurements = {}
    if len(sols) == len(solutions):  # one solution per file: its measurement records
        for path, label in zip(solutions, labels, strict=True):
            mp = measurements_path(path)
            if mp.is_file():
                measurements[label] = pd.read_csv(mp)
    ref = read_reference(reference) if reference else None
    options = {"solutions": list(solutions), "reference": reference, "log": list(logs),
               "boresight": boresight, "time_offset": time_offset, "reference_time": ref_time,
               "lever_arm": lever_arm or (list(la) if la else None),
               "reference_lever_arm": ref_lever_arm, "max_gap_s": max_gap_s,
               "plan_replays": list(replays)}
    inp = report_inputs(sols, names=labels, reference=ref, log=log, align_config=cfg,
                        options=options, title=title, measurements=measurements,
                        planner_replays=by_name)
    write_html(out, inp)
    click.echo(f"wrote {Path(out)}")
