"""`mavpost process`: turn logs into navigation solutions."""

from __future__ import annotations

from typing import Any

import click

from mavpost.cli.common import Progress, not_built, progress_option
from mavpost.errors import ConfigError, DataError


@click.group()
def process() -> None:
    """Turn a log into a navigation solution."""


def no_solution_reason(table: Any, elev_mask_deg: float, systems: str) -> str:
    """Why a GNSS solution has no position at any epoch, from its ``spp_flags`` and
    ``n_sat`` columns (one clause a user can act on)."""
    from mavpost.gnss.spp import SppFlag

    n = len(table)
    if n == 0:
        return "the logs hold no observation epoch"
    flags = table["spp_flags"].to_numpy().astype(int) if "spp_flags" in table else None
    if flags is None:
        return "no epoch had a solution"
    n_sat = table["n_sat"].to_numpy() if "n_sat" in table else None
    most = int(n_sat.max()) if n_sat is not None and len(n_sat) else 0
    if (flags & SppFlag.TOO_FEW_SATS).sum() * 2 >= n:
        return (f"too few satellites above the {elev_mask_deg:g}° elevation mask with systems "
                f"{systems} (at most {most} at one epoch, 4 are needed); lower --elev-mask "
                "or add systems")
    if (flags & SppFlag.HIGH_DOP).sum() * 2 >= n:
        return "the satellite geometry was too weak at every epoch (DOP above the limit)"
    if (flags & SppFlag.NOT_CONVERGED).sum() * 2 >= n:
        return "the position did not converge at any epoch (check the observation file)"
    return "every epoch's fix failed the fault test (check the observations and options)"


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
@click.option("-o", "--output", type=click.Path(), required=True,
              help="Solution file (.csv); its configuration goes beside it (.json).  The "
                   "folder must exist.")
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
@click.option("--mixed-receivers", is_flag=True,
              help="Accept observation files of different receivers (marker, receiver, "
                   "antenna or approximate position differ), refused otherwise.")
@progress_option
def process_log(paths: tuple[str, ...], filter_name: str, output: str, systems: str,
                elev_mask_deg: float, iono: str, velocity: str, mixed_receivers: bool,
                progress: bool | None) -> None:
    """Process the log files PATHS (RINEX obs/nav, MCAP, UBX, ...) into a solution.

    A run that gives no position at any epoch writes nothing and exits with code 3.
    """
    from mavpost.fileio import check_output_file, sidecar_path

    check_output_file(output, what="-o", inputs=paths)
    check_output_file(sidecar_path(output), what="the configuration file beside -o",
                      inputs=paths)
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
    with Progress("process log", 3, progress) as bar:
        with bar.step(f"reading {len(paths)} input{'s' if len(paths) > 1 else ''}"):
            log = open_log(paths, mixed_receivers=mixed_receivers)
        n_ep = 0 if log.gnss_epochs is None else len(log.gnss_epochs)
        with bar.step(f"positions and velocities of {n_ep} epochs"):
            sol = gnss_solution(log, cfg)
        tab = sol.table
        n_pos = int(tab["lat_rad"].notna().sum())
        if n_pos == 0:
            raise DataError(f"no position at any of the {len(tab)} epochs: "
                            f"{no_solution_reason(tab, elev_mask_deg, ''.join(sys_t))}; "
                            "nothing was written")
        with bar.step("writing"):
            path = write_solution_csv(output, sol)
    n_vel = int(tab["vn_mps"].notna().sum())
    click.echo(f"{path}: {len(tab)} epochs, {n_pos} positions (SPP {''.join(sys_t)}), "
               f"{n_vel} velocities ({sol.config['velocity_method'].split(' ')[0]}); "
               f"configuration in {sidecar_path(path).name}")
