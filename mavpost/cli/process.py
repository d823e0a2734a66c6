"""`mavpost process`: turn logs into navigation solutions."""

from __future__ import annotations

from typing import Any

import click

from mavpost.cli.common import (
    Progress,
    echo_warnings,
    progress_option,
    reader_options,
    reader_options_from,
)
from mavpost.errors import DataError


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
    type=click.Choice(["tdcp20", "tdcp17", "doppler20", "doppler17", "loose", "gnss", "spp"]),
    default="tdcp20",
    show_default=True,
    help="Estimator: the GNSS/INS filter with 20 or 17 states aided by time-differenced "
         "carrier phase (tdcp*) or Doppler (doppler*), the GNSS/INS filter aided by a "
         "receiver's position and velocity (loose), or GNSS alone: a filter with a "
         "motion model (gnss) or epoch by epoch (spp).",
)
@click.option("-o", "--output", type=click.Path(), required=True,
              help="Solution file (.csv or .mcap; the folder must exist).  A CSV solution's "
                   "configuration goes beside it (.json); the filters also write "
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
@click.option("--systems", default="auto", show_default=True,
              help="GNSS constellations: letters of G (GPS), E (Galileo), C (BeiDou), "
                   "J (QZSS), e.g. G, GE, GEC.  auto: with --filter spp every system the "
                   "log has; with the GNSS/INS filters GPS only, as they estimate one "
                   "receiver clock and no bias between systems (they take one system).")
@click.option("--elev-mask", "elev_mask_deg", type=float, default=None,
              help="Elevation mask, degrees (0 to below 90; default 10, or the filter "
                   "profile's).")
@click.option("--iono", type=click.Choice(["auto", "klobuchar", "none"]), default=None,
              help="Ionosphere model: auto uses the GPS broadcast (Klobuchar) model when the "
                   "navigation data hold its coefficients, else none (with a warning); "
                   "default auto, or the filter profile's.")
@click.option("--velocity", type=click.Choice(["auto", "tdcp", "doppler", "none"]),
              default="auto", show_default=True,
              help="Velocity for --filter spp: TDCP where carrier phase exists, else Doppler.")
@click.option("--mixed-receivers", is_flag=True,
              help="Accept observation files of different receivers (marker, receiver, "
                   "antenna or approximate position differ), refused otherwise.")
@click.option("--aiding", type=click.Choice(["auto", "pos", "receiver", "spp"]),
              default="auto", show_default=True,
              help="What --filter loose is aided with: an RTKLIB .pos among the inputs (pos), "
                   "the receiver's own solution in the log (receiver), or mavpost's GNSS "
                   "solution from raw measurements (spp); auto takes the first that exists.")
@reader_options
@progress_option
def process_log(paths: tuple[str, ...], filter_name: str, output: str, smoother: str,
                config_path: str | None, outages: tuple[str, ...], rate_hz: float | None,
                systems: str, elev_mask_deg: float | None, iono: str | None, velocity: str,
                mixed_receivers: bool, aiding: str, imu_mapping: str | None,
                imu_axes: str | None,
                imu_mount_rpy: str | None, topics: tuple[str, ...],
                progress: bool | None) -> None:
    """Process the log files PATHS (RINEX obs/nav, MCAP, UBX, ULog, ...) into a solution.

    A run that gives no solution writes nothing and exits with code 3.
    """
    from mavpost.fileio import check_output_file, sidecar_path

    check_output_file(output, what="-o", inputs=paths)
    check_output_file(sidecar_path(output), what="the configuration file beside -o",
                      inputs=paths)
    from dataclasses import replace

    from mavpost.gnss.config import SIGNAL_BANDS, GnssModelConfig, parse_systems, systems_in

    # The GNSS measurement model is validated before any file is read.
    auto = systems.strip().lower() == "auto"
    model = GnssModelConfig(
        systems=tuple(s for s, _, _ in SIGNAL_BANDS) if auto else parse_systems(systems),
        elev_mask_deg=10.0 if elev_mask_deg is None else elev_mask_deg,
        iono=iono or "auto")
    options = reader_options_from(imu_mapping, imu_axes, imu_mount_rpy, topics)
    if filter_name != "spp":
        _process_filter(paths, filter_name, output, smoother, config_path, outages, rate_hz,
                        options, mixed_receivers, progress,
                        gnss={"systems": None if auto else "".join(model.systems),
                              "elev_mask_deg": elev_mask_deg, "iono": iono},
                        aiding=aiding)
        return
    from mavpost.formats.registry import open_log
    from mavpost.formats.solution_csv import write_solution_csv
    from mavpost.gnss.pipeline import GnssConfig, gnss_solution
    from mavpost.gnss.spp import SppConfig

    cfg = GnssConfig(spp=SppConfig(model=model), velocity=velocity)
    with Progress("process log", 3, progress) as bar:
        with bar.step(f"reading {len(paths)} input{'s' if len(paths) > 1 else ''}"):
            log = open_log(paths, options, mixed_receivers=mixed_receivers)
        echo_warnings(log)
        if auto and log.gnss_obs is not None and len(log.gnss_obs):
            have = systems_in(log.gnss_obs["sat"], model.systems)
            if have:
                model = replace(model, systems=have)
                cfg = GnssConfig(spp=SppConfig(model=model), velocity=velocity)
        n_ep = 0 if log.gnss_epochs is None else len(log.gnss_epochs)
        with bar.step(f"positions and velocities of {n_ep} epochs"):
            sol = gnss_solution(log, cfg)
        tab = sol.table
        n_pos = int(tab["lat_rad"].notna().sum())
        if n_pos == 0:
            why = no_solution_reason(tab, model.elev_mask_deg, "".join(model.systems))
            raise DataError(f"no position at any of the {len(tab)} epochs: {why}"
                            "; nothing was written")
        for note in sol.config.get("warnings", []):
            click.echo(f"mavpost: warning: {note}", err=True)
        with bar.step("writing"):
            path = write_solution_csv(output, sol)
    n_vel = int(tab["vn_mps"].notna().sum())
    used = ", ".join(f"{s} {n}" for s, n in sol.config["satellites_used"].items())
    click.echo(f"{path}: {len(tab)} epochs, {n_pos} positions (SPP {''.join(model.systems)}; "
               f"satellites used {used}), "
               f"{n_vel} velocities ({sol.config['velocity_method'].split(' ')[0]}); "
               f"configuration in {sidecar_path(path).name}")


def _process_filter(paths: tuple[str, ...], filter_name: str, output: str, smoother: str,
                    config_path: str | None, outages: tuple[str, ...],
                    rate_hz: float | None, options: dict[str, Any], mixed_receivers: bool,
                    progress: bool | None, gnss: dict[str, Any],
                    aiding: str = "auto") -> None:
    """The GNSS/INS filter branch of ``process log`` (logic in mavpost.fusion)."""
    if filter_name in ("loose", "gnss") and smoother != "none":
        from mavpost.errors import ConfigError

        raise ConfigError(f"--smoother {smoother} runs over the tightly-coupled filters; "
                          f"use --smoother none with --filter {filter_name}")
    from mavpost.formats.registry import open_log
    from mavpost.fusion.config import FilterConfig, filter_gnss_model, load_config
    from mavpost.fusion.filter import parse_outage, resample, run_filter
    from mavpost.fusion.output import check_output_path, write_result
    from mavpost.gnss.config import parse_systems

    check_output_path(output)
    windows = [parse_outage(o) for o in outages]
    # the GNSS model choices are checked before reading (the profile's are checked again)
    FilterConfig(variant=filter_name, gnss=filter_gnss_model(
        {k: (parse_systems(v) if k == "systems" else v) for k, v in gnss.items()
         if v is not None}))
    if filter_name != "loose":  # only the loose filter uses a stored reference solution
        options = {**options, "mcap": {**options.get("mcap", {}),
                                       "skip": ("reference", "laser")}}
    with Progress("process log", 3 if smoother == "none" else 4, progress) as bar:
        with bar.step(f"reading {len(paths)} input{'s' if len(paths) > 1 else ''}"):
            log = open_log(paths, options, mixed_receivers=mixed_receivers)
        echo_warnings(log)
        if filter_name == "loose" and (log.imu is None or len(log.imu) == 0):
            raise DataError("the log has no IMU samples; the loose filter needs them "
                            "(--filter gnss or spp work without an IMU)")
        cfg = load_config(filter_name, log.meta.sensor_specs, config_path, **gnss)
        with bar.step(f"{filter_name} filter"):
            if filter_name == "loose":
                from mavpost.fusion.loose import run_loose

                result = run_loose(log, cfg, windows, aiding=aiding)
            elif filter_name == "gnss":
                from mavpost.fusion.gnss_only import run_gnss_filter

                result = run_gnss_filter(log, cfg, windows)
            else:
                result = run_filter(log, cfg, windows, store_rts=smoother == "rts")
        if smoother == "rts":
            from mavpost.fusion.rts import rts_smooth

            with bar.step("RTS smoother"):
                result = rts_smooth(result)
        if smoother == "gtsam":
            from mavpost.fusion.smoother import run_smoother

            with bar.step("GTSAM smoother"):
                res = run_smoother(log, filter_result=result, outages=windows, gnss=cfg.gnss)
            with bar.step("writing"):
                sol_path, meas_path = write_result(output, res)  # type: ignore[arg-type]
            m = res.measurements
            counts = m["status"].value_counts()
            click.echo(f"{sol_path}: {len(res.solution.table)} epochs (gtsam smoother, "
                       f"{res.stats.iterations} iterations, {res.timings['total']:.1f} s); "
                       f"{meas_path}: {int(counts.get('used', 0))} used, "
                       f"{int(counts.get('down-weighted', 0))} down-weighted, "
                       f"{int(counts.get('rejected', 0))} rejected of {len(m)} measurements")
            return
        if rate_hz is not None:
            result = resample(result, rate_hz)
        with bar.step("writing"):
            sol_path, meas_path = write_result(output, result)
    tab = result.solution.table
    m = result.measurements
    if filter_name == "gnss":
        down = int((m["reason"] == "down-weighted").sum())
        click.echo(f"{sol_path}: {len(tab)} epochs (gnss filter, no IMU, "
                   f"{result.config['states']} states); {meas_path}: "
                   f"{int(m['used'].sum())} of {len(m)} measurements used, {down} of them "
                   "down-weighted")
        return
    th = result.config["t_heading_valid_gps_s"]
    heading = (f"heading valid from {th - float(tab['t_gps_s'].iloc[0]):.2f} s"
               if th == th else "no heading found (no manoeuvre to observe it)")
    aided = (f", aided by {result.config['aiding_source']}"
             if "aiding_source" in result.config else "")
    click.echo(f"{sol_path}: {len(tab)} rows ({result.solution.name}, "
               f"{result.config['states']} states{aided}, "
               f"{result.config['alignment']} alignment, {heading}); {meas_path}: "
               f"{int(m['used'].sum())} of {len(m)} measurements used")
