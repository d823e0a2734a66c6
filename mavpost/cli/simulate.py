"""`mavpost simulate`: simulated flights and sensors."""

from __future__ import annotations

import click


@click.group()
def simulate() -> None:
    """Simulate flights and sensors."""


@simulate.command("flight")
@click.argument("outdir", type=click.Path())
@click.option("--seed", type=int, default=1, show_default=True)
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False),
              help="TOML file overriding any subset of the configuration.")
@click.option("--figure", "figure_path", type=click.Path(dir_okay=False),
              help="Also write the roll angle / satellites tracked figure (PNG).")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar (default: when stderr is a terminal).")
def simulate_flight(outdir: str, seed: int, config_path: str | None, figure_path: str | None,
                    progress: bool | None) -> None:
    """Simulate the sample flight (or another) into OUTDIR.

    Writes flight.mcap (IMU, temperature, laser, reference), flight.obs and flight.nav
    (RINEX 3), reference.csv (with reference.json), truth.npz and truth.json (never
    read by processing) and config.toml (the full configuration).  The default
    configuration and seed 1 give the bundled sample flight.  OUTDIR is created if
    missing; the folder above it must exist.
    """
    from mavpost.fileio import check_output_dir, check_output_file, sidecar_path

    check_output_dir(outdir, what="OUTDIR")
    if figure_path:
        check_output_file(figure_path, what="--figure")
    from mavpost.sim.config import SimConfig, load_config
    from mavpost.sim.flight import FlightResult
    from mavpost.sim.flight import simulate_flight as run

    cfg = load_config(config_path) if config_path else SimConfig()
    kept: list[FlightResult] = []
    paths = run(cfg, seed, outdir, progress=progress,
                on_result=kept.append if figure_path else None)
    for p in paths.all():
        click.echo(f"{p}  ({p.stat().st_size / 1e6:.2f} MB)")
        if p.suffix == ".csv" and sidecar_path(p).is_file():
            click.echo(f"{sidecar_path(p)}  (its configuration)")
    if figure_path:
        from mavpost.reports.figures import flight_roll_and_satellites, save_png

        click.echo(str(save_png(flight_roll_and_satellites(kept[0]), figure_path)))
