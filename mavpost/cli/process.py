"""`mavpost process`: turn logs into navigation solutions."""

from __future__ import annotations

import click

from mavpost.cli.common import echo_warnings, not_built, reader_options, reader_options_from
from mavpost.errors import ConfigError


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
              help="GNSS constellations for --filter spp, e.g. G, GE, GEC.")
@click.option("--elev-mask", "elev_mask_deg", type=float, default=10.0, show_default=True,
              help="Elevation mask for --filter spp, degrees.")
@click.option("--iono", type=click.Choice(["klobuchar", "none"]), default="klobuchar",
              show_default=True,
              help="Ionosphere model for --filter spp (Klobuchar needs the GPS broadcast "
                   "coefficients).")
@click.option("--velocity", type=click.Choice(["auto", "tdcp", "doppler", "none"]),
              default="auto", show_default=True,
              help="Velocity for --filter spp: TDCP where carrier phase exists, else Doppler.")
@reader_options
def process_log(paths: tuple[str, ...], filter_name: str, output: str, systems: str,
                elev_mask_deg: float, iono: str, velocity: str, imu_mapping: str | None,
                imu_axes: str | None, imu_mount_rpy: str | None,
                topics: tuple[str, ...]) -> None:
    """Process the log files PATHS (RINEX obs/nav, MCAP, UBX, ...) into a solution."""
    if filter_name != "spp":
        raise not_built(f"process log --filter {filter_name}")
    from mavpost.formats.registry import open_log
    from mavpost.formats.solution_csv import write_solution_csv
    from mavpost.gnss.pipeline import GnssConfig, gnss_solution
    from mavpost.gnss.spp import SppConfig

    sys_t = tuple(dict.fromkeys(systems.upper().replace(",", "")))
    if not sys_t:
        raise ConfigError("--systems is empty; give e.g. G or GE")
    cfg = GnssConfig(spp=SppConfig(systems=sys_t, elev_mask_deg=elev_mask_deg, iono=iono),
                     velocity=velocity)
    log = open_log(paths, reader_options_from(imu_mapping, imu_axes, imu_mount_rpy, topics))
    echo_warnings(log)
    sol = gnss_solution(log, cfg)
    path = write_solution_csv(output, sol)
    tab = sol.table
    n_pos = int(tab["lat_rad"].notna().sum())
    n_vel = int(tab["vn_mps"].notna().sum())
    click.echo(f"{path}: {len(tab)} epochs, {n_pos} positions (SPP {''.join(sys_t)}), "
               f"{n_vel} velocities ({sol.config['velocity_method'].split(' ')[0]})")
