"""`mavpost demo`: the main job on the bundled sample flight."""

from __future__ import annotations

import click

from mavpost.cli.common import Progress, progress_option


@click.command()
@click.option("-o", "--outdir", type=click.Path(), default="mavpost-demo",
              show_default=True,
              help="Where the results go (created if missing; the folder above must exist).")
@progress_option
def demo(outdir: str, progress: bool | None) -> None:
    """Run the main job on the bundled sample flight and compare with its reference.

    Today that is the GNSS-only solution (SPP positions, TDCP velocities); the
    integrated GPS/INS filters and the HTML report join as they are built.  It takes
    some seconds; the first run on a machine also compiles mavpost's numerical code
    once, which can take a minute or more.
    """
    from mavpost.fileio import check_output_dir, sidecar_path

    check_output_dir(outdir, what="-o")
    from mavpost.demo import run_demo

    with Progress("demo", 1, progress) as bar:
        bar.note("demo: processing the sample flight (the first run on this machine also "
                 "compiles the numerical code once)")
        with bar.step("sample flight: read, solve, compare, write"):
            res = run_demo(outdir)
    click.echo(f"sample flight: {res.n_epochs['gnss']} GNSS epochs with a position")
    for name, st in res.stats.items():
        def rms(cols: tuple[str, ...], st: dict = st) -> str:
            return " / ".join(f"{st[c]['rms']:.3g}" if st[c].get("n") else "-" for c in cols)
        click.echo(f"{name} vs reference, RMS N/E/D: position "
                   f"{rms(('dn_m', 'de_m', 'dd_m'))} m, velocity "
                   f"{rms(('dvn_mps', 'dve_mps', 'dvd_mps'))} m/s")
    for p in res.files:
        click.echo(f"wrote {p}")
        if p.suffix == ".csv" and sidecar_path(p).is_file():
            click.echo(f"wrote {sidecar_path(p)}")
