"""`mavpost process`: turn logs into navigation solutions."""

from __future__ import annotations

import sys
from typing import Any

import click

from mavpost.cli.common import not_built
from mavpost.errors import ConfigError


@click.group()
def process() -> None:
    """Turn a log into a navigation solution."""


@process.command("log")
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True))
@click.option(
    "--filter",
    "filter_name",
    type=click.Choice(["tdcp20", "tdcp17", "doppler20", "doppler17", "loose", "gnss", "spp"]),
    default="tdcp20",
    show_default=True,
    help="Estimator: the GNSS/INS filter with 20 or 17 states aided by time-differenced "
         "carrier phase (tdcp*) or Doppler (doppler*), or GNSS alone (spp).",
)
@click.option("-o", "--output", type=click.Path(), required=True,
              help="Solution file (.csv or .mcap); the filters also write "
                   "NAME.measurements.csv beside it.")
@click.option("--smoother", type=click.Choice(["none", "rts", "gtsam"]), default="none",
              show_default=True, help="Smoother run over the forward filter.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False),
              default=None, help="Filter profile (TOML) with the sensors' datasheet figures; "
                                 "overrides the figures the log carries.")
@click.option("--gnss-outage", "outages", multiple=True, metavar="START:DURATION",
              help="Withhold GNSS aiding from START for DURATION seconds (from the log "
                   "start); repeatable.")
@click.option("--rate", "rate_hz", type=float, default=None,
              help="Output rate of the filter solution, Hz (default: every IMU sample).")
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
def process_log(paths: tuple[str, ...], filter_name: str, output: str, smoother: str,
                config_path: str | None, outages: tuple[str, ...], rate_hz: float | None,
                systems: str, elev_mask_deg: float, iono: str, velocity: str) -> None:
    """Process the log files PATHS (RINEX obs/nav, MCAP, UBX, ...) into a solution."""
    if filter_name != "spp":
        _process_filter(paths, filter_name, output, smoother, config_path, outages, rate_hz)
        return
    from mavpost.formats.registry import open_log
    from mavpost.formats.solution_csv import write_solution_csv
    from mavpost.gnss.pipeline import GnssConfig, gnss_solution
    from mavpost.gnss.spp import SppConfig

    sys_t = tuple(dict.fromkeys(systems.upper().replace(",", "")))
    if not sys_t:
        raise ConfigError("--systems is empty; give e.g. G or GE")
    cfg = GnssConfig(spp=SppConfig(systems=sys_t, elev_mask_deg=elev_mask_deg, iono=iono),
                     velocity=velocity)
    sol = gnss_solution(open_log(paths), cfg)
    path = write_solution_csv(output, sol)
    tab = sol.table
    n_pos = int(tab["lat_rad"].notna().sum())
    n_vel = int(tab["vn_mps"].notna().sum())
    click.echo(f"{path}: {len(tab)} epochs, {n_pos} positions (SPP {''.join(sys_t)}), "
               f"{n_vel} velocities ({sol.config['velocity_method'].split(' ')[0]})")


def _process_filter(paths: tuple[str, ...], filter_name: str, output: str, smoother: str,
                    config_path: str | None, outages: tuple[str, ...],
                    rate_hz: float | None) -> None:
    """The GNSS/INS filter branch of ``process log`` (logic in mavpost.fusion)."""
    if filter_name in ("loose", "gnss"):
        raise not_built(f"process log --filter {filter_name}")
    if smoother != "none":
        raise not_built(f"process log --smoother {smoother}")
    from mavpost.formats.registry import open_log
    from mavpost.fusion.config import load_config
    from mavpost.fusion.filter import parse_outage, resample, run_filter
    from mavpost.fusion.output import check_output_path, write_result

    check_output_path(output)
    windows = [parse_outage(o) for o in outages]
    log = open_log(paths)
    cfg = load_config(filter_name, log.meta.sensor_specs, config_path)
    make_bar: Any = click.progressbar
    bar_cm = make_bar(length=1000, label=filter_name, file=sys.stderr)
    with bar_cm as bar:
        state = {"done": 0}

        def progress(frac: float) -> None:
            k = int(frac * 1000)
            bar.update(k - state["done"])
            state["done"] = k

        result = run_filter(log, cfg, windows, progress=progress)
    if rate_hz is not None:
        result = resample(result, rate_hz)
    sol_path, meas_path = write_result(output, result)
    tab = result.solution.table
    m = result.measurements
    th = result.config["t_heading_valid_gps_s"]
    click.echo(f"{sol_path}: {len(tab)} rows ({filter_name}, {result.config['states']} states, "
               f"{result.config['alignment']} alignment, heading valid from "
               f"{th - float(tab['t_gps_s'].iloc[0]):.2f} s); {meas_path}: "
               f"{int(m['used'].sum())} of {len(m)} measurements used")
