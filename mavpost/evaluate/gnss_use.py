"""How the GNSS measurements of a log were used: sky positions and per-satellite counts.

From the log's observations and ephemerides, by single point positioning
(:func:`mavpost.gnss.spp.spp_log`): each pseudorange's elevation and azimuth, whether the
solution used it or RAIM rejected it, and per satellite the loss-of-lock indicator
flags the receiver set on its carrier phase (the receiver's own slip flags).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from mavpost.errors import DataError
from mavpost.gnss.spp import SppConfig, spp_log
from mavpost.log import FlightLog

LLI_LOSS_OF_LOCK = 1


@dataclass(frozen=True)
class GnssUse:
    """Measurement use of a log.

    Attributes:
        sky: one row per (epoch, satellite) with an ephemeris: ``t_gps_s, sat, el_rad,
            az_rad, used, rejected``.
        per_satellite: one row per satellite: ``sat, observations, used, rejected,
            slips_lli`` (counts).
        n_epochs: epochs with observations; n_sats_tracked: (E,) satellites with a
            pseudorange per epoch, at ``t_epochs_gps_s``.
    """

    sky: pd.DataFrame
    per_satellite: pd.DataFrame
    t_epochs_gps_s: np.ndarray
    n_sats_tracked: np.ndarray


def satellites_tracked(log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """(epoch times, satellites with a pseudorange per epoch) of a log's observations."""
    obs = log.gnss_obs
    if obs is None or len(obs) == 0:
        raise DataError("the log holds no GNSS observations")
    have = obs[np.isfinite(obs["pr_m"].to_numpy(np.float64))]
    n = have.groupby("t_gps_s")["sat"].nunique()
    return n.index.to_numpy(np.float64), n.to_numpy(np.int64)


def gnss_use(log: FlightLog, config: SppConfig | None = None) -> GnssUse:
    """Measurement use of the log's GNSS data (module docstring).

    Raises:
        DataError: no observations or no ephemerides.
    """
    res = spp_log(log, config)
    r = res.residuals
    obs = log.gnss_obs
    assert obs is not None  # spp_log raised otherwise
    sky = pd.DataFrame({"t_gps_s": r["t_gps_s"].to_numpy(np.float64),
                        "sat": r["sat"].astype(str).to_numpy(),
                        "el_rad": r["el_rad"].to_numpy(np.float64),
                        "az_rad": r["az_rad"].to_numpy(np.float64),
                        "used": r["used"].to_numpy(bool),
                        "rejected": r["excluded"].to_numpy(bool)})
    per = sky.groupby("sat").agg(observations=("used", "size"), used=("used", "sum"),
                                 rejected=("rejected", "sum"))
    lli = obs.assign(slip=(obs["lli"].to_numpy().astype(np.uint8) & LLI_LOSS_OF_LOCK) != 0)
    slips = lli.groupby(lli["sat"].astype(str))["slip"].sum()
    per = per.join(slips.rename("slips_lli"), how="left").fillna({"slips_lli": 0})
    per = per.reset_index().astype({"observations": np.int64, "used": np.int64,
                                    "rejected": np.int64, "slips_lli": np.int64})
    t_ep, n_tr = satellites_tracked(log)
    return GnssUse(sky, per, t_ep, n_tr)
