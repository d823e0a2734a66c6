"""`mavpost demo`: the main job on the bundled sample flight."""

from __future__ import annotations

import click


@click.command()
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default="mavpost-demo",
              show_default=True, help="Where the results go.")
def demo(outdir: str) -> None:
    """Run the main job on the bundled sample flight and compare with its reference.

    Today that is the GNSS-only solution (SPP positions, TDCP velocities); the
    integrated GPS/INS filters and the HTML report join as they are built.
    """
    from mavpost.demo import run_demo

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
