"""The GNSS measurement table the filter uses, built once with :mod:`mavpost.gnss`.

Nothing is re-derived here: receiver clock jumps of whole milliseconds are found and
removed (:func:`~mavpost.gnss.slips.detect_clock_jumps`, ``repair_clock_jumps``),
cycle slips flagged (:func:`~mavpost.gnss.slips.detect_slips`, which break the carrier
tracks of the observation index), and the corrected-observation table
(:func:`~mavpost.gnss.corrected.corrected_observations`) is evaluated at the SPP
positions (interpolated over epochs without one, e.g. under four satellites: the
position only sets elevation and atmosphere).  The per-epoch models
(:mod:`mavpost.gnss.models`) then give z_hat and the antenna-position gradients that
:mod:`mavpost.fusion.measurements` maps onto the error state.

The model configuration is the filter configuration's ``gnss`` field
(:func:`mavpost.fusion.config.filter_gnss_model`): the code, phase and Doppler terms
are σ/sin(el) with the datasheet's zenith figures (``gnss.code_sigma_zenith_m``,
``gnss.phase_sigma_m``, ``gnss.doppler_sigma_mps``); the layer adds the broadcast
orbit/clock and residual-atmosphere terms to the code σ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mavpost.errors import DataError
from mavpost.fusion.config import FilterConfig
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import CorrectedObs, corrected_observations
from mavpost.gnss.slips import detect_clock_jumps, detect_slips, repair_clock_jumps
from mavpost.gnss.spp import SppResult
from mavpost.gnss.weights import MIN_SIN_EL
from mavpost.log import FlightLog

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class FilterGnss:
    """The corrected table and what the filter reports about its preparation.

    Attributes:
        table: :class:`~mavpost.gnss.corrected.CorrectedObs` with receiver columns.
        white_sigma_m: (M,) the datasheet's white code noise of each row, m (the rest of
            the layer's code σ is the slowly varying model error).
        clock_jump_epochs: (J,) epoch tags where a receiver clock jump was removed.
    """

    table: CorrectedObs
    white_sigma_m: FloatArray
    clock_jump_epochs: FloatArray


def model_config(cfg: FilterConfig) -> GnssModelConfig:
    """The filter's GNSS model configuration: ``cfg.gnss`` (kept for callers that
    predate the field)."""
    return cfg.gnss


def prepare_gnss(log: FlightLog, spp: SppResult, cfg: FilterConfig) -> FilterGnss:
    """The filter's GNSS table of a log (see the module docstring).

    Raises:
        DataError: no observations, no navigation data, or no SPP position at all.
    """
    if log.gnss_obs is None or log.ephemeris is None or len(log.gnss_obs) == 0:
        raise DataError("the log has no GNSS observations or no navigation data; the "
                        "filter needs both (give the RINEX observation and navigation files)")
    obs = log.gnss_obs.sort_values(["t_gps_s", "sat"], kind="stable").reset_index(drop=True)
    jumps = detect_clock_jumps(obs)
    obs = repair_clock_jumps(obs, jumps)
    slips = detect_slips(obs).reasons
    mcfg = model_config(cfg)
    tab = corrected_observations(obs, log.ephemeris, log.iono, mcfg, slip_reasons=slips,
                                 source=", ".join(log.meta.sources))
    fin = np.all(np.isfinite(spp.r_e_m), axis=1)
    if not fin.any():
        raise DataError("no epoch of the log has a GNSS position (SPP); the filter cannot "
                        "start: check that the navigation file covers the observations")
    t_ep = tab.t_epoch_s
    r = np.stack([np.interp(t_ep, spp.t_gps_s[fin], spp.r_e_m[fin, i]) for i in range(3)],
                 axis=1)
    clk = np.interp(t_ep, spp.t_gps_s[fin], spp.clk_s[fin, 0])
    tab = tab.with_receiver(r, clk)
    s = np.maximum(np.sin(np.nan_to_num(tab.el_rad, nan=math.pi / 2)), MIN_SIN_EL)
    white = np.sqrt(mcfg.code_a_m ** 2 + (mcfg.code_b_m / s) ** 2)
    return FilterGnss(tab, white, jumps["t_gps_s"].to_numpy(np.float64))
