"""`mavpost demo`: the main job on the bundled sample flight."""

from __future__ import annotations

import sys
import time

import click

from mavpost.cli.common import progress_option


@click.command()
@click.argument("outdir", required=False, type=click.Path())
@click.option("-o", "--outdir", "outdir_opt", type=click.Path(), default=None,
              help="Where the results go (same as OUTDIR).  [default: mavpost-demo]")
@click.option("--estimator", "estimators", multiple=True,
              help="Run only this estimator (tdcp17, tdcp20, smoother, gnss); may be "
              "repeated.  [default: tdcp17, tdcp20, smoother]")
@progress_option
def demo(outdir: str | None, outdir_opt: str | None, estimators: tuple[str, ...],
         progress: bool | None) -> None:
    """Run the main job on the bundled sample flight into OUTDIR (default mavpost-demo).

    Processes the flight with each estimator, compares the solutions with the flight's
    reference navigation system, and writes the solutions, the statistics (JSON) and
    the HTML report; prints the report's path and the Table-1 numbers.  The first run on
    a machine also compiles mavpost's numerical code once, which can take a minute or more.
    """
    from mavpost.demo import run_demo, select_estimators
    from mavpost.fileio import check_output_dir

    if outdir and outdir_opt and outdir != outdir_opt:
        raise click.UsageError("give the output folder once (OUTDIR or --outdir)")
    target = check_output_dir(outdir or outdir_opt or "mavpost-demo", what="output folder")
    t0 = time.monotonic()
    show = sys.stderr.isatty() if progress is None else progress

    def step(msg: str) -> None:
        if show:
            click.echo(f"{time.monotonic() - t0:6.1f} s  {msg}", err=True)

    step("processing the sample flight (the first run on this machine also compiles "
         "the numerical code once)")
    res = run_demo(target, progress=step, estimators=select_estimators(estimators))
    for p in res.files:
        click.echo(f"wrote {p}")
    click.echo(res.table)
    click.echo(f"report: {res.report}")
