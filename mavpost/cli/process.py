"""`mavpost process`: turn logs into navigation solutions."""

from __future__ import annotations

import click

from mavpost.cli.common import not_built
from mavpost.errors import DataError


@click.group()
def process() -> None:
    """Turn a log into a navigation solution."""


@process.command("log")
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True))
@click.option(
    "--filter",
    "filter_name",
    type=click.Choice(["spp", "eskf17", "eskf20", "smoother"]),
    default="eskf20",
    show_default=True,
    help="Estimator to run.",
)
@click.option("-o", "--output", type=click.Path(), required=True, help="Solution file (.csv).")
@click.option("--systems", default="G", show_default=True,
              help="GNSS constellations: letters of G (GPS), E (Galileo), C (BeiDou), "
                   "J (QZSS), e.g. G, GE, GEC.")
@click.option("--elev-mask", "elev_mask_deg", type=float, default=10.0, show_default=True,
              help="Elevation mask, degrees (0 to below 90).")
@click.option("--iono", type=click.Choice(["auto", "klobuchar", "none"]), default="auto",
              show_default=True,
              help="Ionosphere model: auto uses the GPS broadcast (Klobuchar) model when the "
                   "navigation data hold its coefficients, else none (with a warning).")
@click.option("--velocity", type=click.Choice(["auto", "tdcp", "doppler", "none"]),
              default="auto", show_default=True,
              help="Velocity for --filter spp: TDCP where carrier phase exists, else Doppler.")
def process_log(paths: tuple[str, ...], filter_name: str, output: str, systems: str,
                elev_mask_deg: float, iono: str, velocity: str) -> None:
    """Process the log files PATHS (RINEX obs/nav, MCAP, UBX, ...) into a solution."""
    from mavpost.gnss.config import GnssModelConfig, parse_systems

    # The GNSS measurement model is validated before any file is read.
    model = GnssModelConfig(systems=parse_systems(systems), elev_mask_deg=elev_mask_deg,
                            iono=iono)
    if filter_name != "spp":
        raise not_built(f"process log --filter {filter_name}")
    from mavpost.formats.registry import open_log
    from mavpost.formats.solution_csv import write_solution_csv
    from mavpost.gnss.pipeline import GnssConfig, gnss_solution
    from mavpost.gnss.spp import SppConfig

    cfg = GnssConfig(spp=SppConfig(model=model), velocity=velocity)
    sol = gnss_solution(open_log(paths), cfg)
    tab = sol.table
    n_pos = int(tab["lat_rad"].notna().sum())
    if n_pos == 0:
        raise DataError(f"no epoch of the {len(tab)} got a position (too few satellites "
                        "above the elevation mask, or no usable signal): nothing was written; "
                        "lower the elevation mask or choose more systems")
    for note in sol.config.get("warnings", []):
        click.echo(f"mavpost: warning: {note}", err=True)
    path = write_solution_csv(output, sol)
    n_vel = int(tab["vn_mps"].notna().sum())
    used = ", ".join(f"{s} {n}" for s, n in sol.config["satellites_used"].items())
    click.echo(f"{path}: {len(tab)} epochs, {n_pos} positions (SPP {''.join(model.systems)}; "
               f"satellites used {used}), "
               f"{n_vel} velocities ({sol.config['velocity_method'].split(' ')[0]})")
