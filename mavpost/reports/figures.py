"""Figure functions: each returns a :class:`matplotlib.figure.Figure` and never shows it.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state), so
they render with any backend; reports save them with the Agg backend.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

from mavpost.fileio import atomic_output

if TYPE_CHECKING:
    from mavpost.sim.flight import FlightResult


def roll_and_satellites(t_roll_s: npt.ArrayLike, roll_rad: npt.ArrayLike,
                        t_sats_s: npt.ArrayLike, n_sats: npt.ArrayLike, *,
                        phases: Mapping[str, tuple[float, float]] | None = None,
                        min_sats: int = 4, time_label: str = "GPS time of day [s]",
                        title: str = "Roll angle and number of GPS satellites tracked"
                        ) -> Figure:
    """Roll angle and satellites tracked against time (the source paper's Figure 4).

    Args:
        t_roll_s: (N,) times of the roll samples, s (any origin, same as ``t_sats_s``).
        roll_rad: (N,) roll angle, rad (shown in degrees).
        t_sats_s: (M,) GNSS epoch times, s.
        n_sats: (M,) satellites tracked per epoch.
        phases: optional {name: (start, end)} in the same time base, drawn as
            labelled bands.
        min_sats: a dashed line at this count (four: a position fix).
        time_label, title: axis label and title.
    Returns:
        The figure (10 × 4.5 in).
    """
    fig = Figure(figsize=(10.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    t_r = np.asarray(t_roll_s, dtype=np.float64)
    t_s = np.asarray(t_sats_s, dtype=np.float64)
    n = np.asarray(n_sats)
    if phases:
        for i, (name, (a, b)) in enumerate(phases.items()):
            if i % 2:
                ax.axvspan(a, b, color="0.93", zorder=0)
            ax.text(0.5 * (a + b), 1.01, name.replace("_", " "), transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=7, color="0.35")
    ax.plot(t_r, np.rad2deg(np.asarray(roll_rad, dtype=np.float64)), color="tab:blue", lw=0.8,
            label="roll angle")
    ax.set_xlabel(time_label)
    ax.set_ylabel("roll angle [°]", color="tab:blue")
    ax.set_ylim(-90, 90)
    ax.set_yticks(np.arange(-90, 91, 30))
    ax.grid(True, lw=0.3)
    ax2 = ax.twinx()
    ax2.step(t_s, n, where="post", color="tab:red", lw=0.8, label="satellites tracked")
    ax2.axhline(min_sats, color="tab:red", ls="--", lw=0.6)
    ax2.set_ylabel("satellites tracked", color="tab:red")
    top = int(max(np.max(n) if n.size else 0, min_sats)) + 1
    ax2.set_ylim(0, top + 1)
    ax2.set_yticks(np.arange(0, top + 1, 1 if top <= 12 else 2))
    ax.set_xlim(min(t_r.min(initial=np.inf), t_s.min(initial=np.inf)),
                max(t_r.max(initial=-np.inf), t_s.max(initial=-np.inf)))
    ax.set_title(title, pad=14)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="lower left", fontsize=8)
    return fig


def flight_roll_and_satellites(result: FlightResult) -> Figure:
    """:func:`roll_and_satellites` of a simulated flight: the reference system's roll and
    the satellites in the observation file, against GPS time of day (as in the paper)."""
    ref = result.log.reference
    if ref is None:
        raise ValueError("the flight has no reference solution")
    day = np.floor(float(result.epochs["t_gps_s"].iloc[0]) / 86400.0) * 86400.0
    t_ref = ref.table["t_gps_s"].to_numpy() - day
    phases = {k: (a - day, b - day) for k, (a, b) in result.trajectory.phase_intervals().items()}
    return roll_and_satellites(t_ref, ref.table["roll_rad"].to_numpy(),
                               result.epochs["t_gps_s"].to_numpy() - day,
                               result.epochs["n_sat"].to_numpy(), phases=phases)


def _time_axis(t_gps_s: npt.ArrayLike) -> tuple[np.ndarray, str]:
    """Times as seconds of the GPS day (as the source paper plots them) and the label."""
    t = np.asarray(t_gps_s, dtype=np.float64)
    fin = t[np.isfinite(t)]
    day = np.floor(fin[0] / 86400.0) * 86400.0 if fin.size else 0.0
    return t - day, "GPS time of day [s]"


def attitude_errors(series: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]], *,
                    title: str = "Attitude errors against the reference") -> Figure:
    """Roll, pitch and yaw errors against time (the source paper's Figure 5).

    Args:
        series: per solution name ``(t_gps_s (N,), errors (N, 3) rad)``.
    Returns:
        The figure (10 × 7 in), one panel per axis, errors in degrees.
    """
    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    axs = fig.subplots(3, 1, sharex=True)
    label = "GPS time of day [s]"
    for name, (t, e) in series.items():
        tt, label = _time_axis(t)
        ee = np.degrees(np.asarray(e, dtype=np.float64))
        for k, ax in enumerate(axs):
            ax.plot(tt, ee[:, k], lw=0.6, label=name)
    for ax, axis in zip(axs, ("roll δΦ", "pitch δΘ", "yaw δΨ"), strict=True):
        ax.set_ylabel(f"{axis} [°]")
        ax.grid(True, lw=0.3)
    axs[-1].set_xlabel(label)
    axs[0].legend(loc="upper right", fontsize=8)
    axs[0].set_title(title)
    return fig


def cumulative_frequencies(curves: Mapping[str, Mapping[str, tuple[npt.ArrayLike,
                                                                   npt.ArrayLike]]], *,
                           unit: str = "°", title: str = "Relative cumulative frequency "
                           "of the absolute attitude errors") -> Figure:
    """Relative cumulative frequency of |error| per axis (the source paper's Figure 6).

    Args:
        curves: per solution name, per axis name ``(sorted |error|, share ≤ it)``.
        unit: the error unit (x axis).
    Returns:
        The figure (10 × 3.8 in), one panel per axis, share in percent.
    """
    axes = list(dict.fromkeys(a for c in curves.values() for a in c))
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, max(len(axes), 1), sharey=True))
    for ax, axis in zip(axs, axes, strict=False):
        for name, c in curves.items():
            if axis in c:
                x, f = c[axis]
                ax.step(np.asarray(x, np.float64), 100.0 * np.asarray(f, np.float64),
                        where="post", lw=0.9, label=name)
        ax.set_xlabel(f"|{axis} error| [{unit}]")
        ax.set_ylim(0, 101)
        ax.set_xlim(left=0)
        ax.grid(True, lw=0.3)
    axs[0].set_ylabel("relative cumulative frequency [%]")
    axs[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    return fig


def ned_errors(series: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]], *, unit: str,
               quantity: str) -> Figure:
    """North, east and down errors against time for several solutions.

    Args:
        series: per solution name ``(t_gps_s (N,), errors (N, 3))`` in ``unit``.
        unit, quantity: axis labels (``"m"``, ``"position"``).
    """
    fig = Figure(figsize=(10.0, 6.0), layout="constrained")
    axs = fig.subplots(3, 1, sharex=True)
    label = "GPS time of day [s]"
    for name, (t, e) in series.items():
        tt, label = _time_axis(t)
        ee = np.asarray(e, dtype=np.float64)
        for k, ax in enumerate(axs):
            ax.plot(tt, ee[:, k], lw=0.6, label=name)
    for ax, axis in zip(axs, ("north", "east", "down"), strict=True):
        ax.set_ylabel(f"{axis} [{unit}]")
        ax.grid(True, lw=0.3)
    axs[-1].set_xlabel(label)
    axs[0].legend(loc="upper right", fontsize=8)
    axs[0].set_title(f"{quantity.capitalize()} errors against the reference")
    return fig


def ground_track(tracks: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]]) -> Figure:
    """Tracks as east/north metres from a common origin.

    Args:
        tracks: per name ``(east_m (N,), north_m (N,))``.
    """
    fig = Figure(figsize=(7.5, 7.0), layout="constrained")
    ax = fig.add_subplot()
    for name, (e, n) in tracks.items():
        ax.plot(np.asarray(e, np.float64), np.asarray(n, np.float64), lw=0.8, label=name)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Ground track")
    return fig


def sky_plot(sat: npt.ArrayLike, az_rad: npt.ArrayLike, el_rad: npt.ArrayLike) -> Figure:
    """Satellite tracks in a polar sky plot (north up, east right, zenith at the centre).

    Args:
        sat: (N,) satellite ids; az_rad, el_rad: (N,) azimuth and elevation, rad.
    """
    fig = Figure(figsize=(6.5, 6.5), layout="constrained")
    from matplotlib.projections.polar import PolarAxes

    ax = fig.add_subplot(projection="polar")
    assert isinstance(ax, PolarAxes)
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    s = np.asarray(sat).astype(str)
    az = np.asarray(az_rad, np.float64)
    zen = 90.0 - np.degrees(np.asarray(el_rad, np.float64))
    for name in sorted(set(s.tolist())):
        m = s == name
        ax.plot(az[m], zen[m], ".", ms=1.5, rasterized=True)
        k = int(np.flatnonzero(m)[-1])
        ax.annotate(name, (az[k], zen[k]), fontsize=7)
    ax.set_rlim(0, 90)
    ax.set_rticks([0, 30, 60, 90])
    ax.set_yticklabels(["90°", "60°", "30°", "0°"])
    ax.set_title("Satellite sky plot (elevation, azimuth)")
    return fig


def satellite_use(sats: Sequence[str], counts: Mapping[str, npt.ArrayLike]) -> Figure:
    """Per-satellite measurement counts as grouped bars.

    Args:
        sats: (S,) satellite ids.
        counts: per category (``"used"``, ``"rejected"``, ``"slips"``) (S,) counts.
    """
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(sats))
    w = 0.8 / max(len(counts), 1)
    for k, (name, c) in enumerate(counts.items()):
        ax.bar(x + (k - (len(counts) - 1) / 2) * w, np.asarray(c, np.float64), w, label=name)
    ax.set_xticks(x)
    ax.set_xticklabels(list(sats), rotation=90, fontsize=7)
    ax.set_ylabel("measurements")
    ax.set_yscale("symlog", linthresh=10)
    ax.grid(True, axis="y", lw=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Measurement use per satellite")
    return fig


def innovations(t_gps_s: npt.ArrayLike, value: npt.ArrayLike, sigma: npt.ArrayLike, *,
                unit: str, title: str) -> Figure:
    """Innovations (or residuals) against time with their ±3σ envelope.

    Args:
        t_gps_s, value, sigma: (N,) time, innovation and its 1σ (``unit``).
    """
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax = fig.add_subplot()
    tt, label = _time_axis(t_gps_s)
    v = np.asarray(value, np.float64)
    sd = np.asarray(sigma, np.float64)
    order = np.argsort(tt, kind="stable")
    # dense point clouds are embedded as an image inside the SVG (axes and text stay vector)
    ax.plot(tt[order], v[order], ".", ms=1.0, color="tab:blue", label="innovation",
            rasterized=True)
    ax.plot(tt[order], 3 * sd[order], ".", ms=0.5, color="tab:red", rasterized=True)
    ax.plot(tt[order], -3 * sd[order], ".", ms=0.5, color="tab:red", label="±3σ",
            rasterized=True)
    inside = np.abs(v) <= 3 * sd
    fin = np.isfinite(v) & np.isfinite(sd)
    share = 100.0 * float(inside[fin].mean()) if fin.any() else float("nan")
    ax.set_xlabel(label)
    ax.set_ylabel(f"[{unit}]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="upper right", markerscale=6)
    ax.set_title(f"{title} ({share:.1f} % inside ±3σ)")
    return fig


def states_over_time(t_gps_s: npt.ArrayLike, columns: Mapping[str, npt.ArrayLike], *,
                     title: str) -> Figure:
    """Estimated sensor states (biases, drifts, clock) against time, one panel each.

    Args:
        t_gps_s: (N,) times; columns: per label (with unit) an (N,) series.
    """
    n = max(len(columns), 1)
    fig = Figure(figsize=(10.0, 1.9 * n + 0.8), layout="constrained")
    axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    tt, label = _time_axis(t_gps_s)
    for ax, (name, y) in zip(axs, columns.items(), strict=False):
        ax.plot(tt, np.asarray(y, np.float64), lw=0.7)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(True, lw=0.3)
    axs[-1].set_xlabel(label)
    axs[0].set_title(title)
    return fig


def svg_text(fig: Figure) -> str:
    """``fig`` rendered as SVG text (no date stamp, fixed ids: the same figure gives the
    same text)."""
    import io

    from matplotlib import rc_context
    from matplotlib.backends.backend_svg import FigureCanvasSVG

    FigureCanvasSVG(fig)
    buf = io.StringIO()
    # text as SVG text (not glyph paths): smaller files, and much faster to write
    with rc_context({"svg.fonttype": "none", "svg.hashsalt": "mavpost"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    return buf.getvalue()


def save_png(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Render ``fig`` with the Agg backend into a PNG at ``path`` (temporary name + rename;
    no creation time or software stamp, so the same figure gives the same bytes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    target = Path(path)
    with atomic_output(target) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    return target
