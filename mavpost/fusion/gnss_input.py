"""The GNSS observations the filter uses, corrected once, in flat per-row arrays.

Every correction comes from :mod:`mavpost.gnss` (satellite states at transmission and
clocks with TGD from :mod:`~mavpost.gnss.ephemeris`, Klobuchar and Saastamoinen from
:mod:`~mavpost.gnss.atmosphere`, slips and receiver clock jumps from
:mod:`~mavpost.gnss.slips`); nothing is re-derived here.  The atmosphere and the
elevation are evaluated at the epoch's SPP position (a 10 m position error changes
them by far less than their own uncertainty); ranges and line-of-sight rows are
computed by the filter at its own antenna position with
:func:`~mavpost.gnss.ephemeris.geometric_range` and
:func:`~mavpost.gnss.spp.design_matrix`.

Receiver clock jumps of whole milliseconds are detected and removed from code and phase
before the filter sees them (the jump epochs are reported); cycle slips flag the phase
row so that no TDCP is formed across it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mavpost.errors import DataError
from mavpost.geo.frames import C_ne, elevation_azimuth_ned, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.atmosphere import klobuchar_delay, saastamoinen_delay
from mavpost.gnss.ephemeris import group_delay_s, select_ephemeris, transmit_states
from mavpost.gnss.slips import detect_clock_jumps, detect_slips, repair_clock_jumps
from mavpost.gnss.spp import SppResult
from mavpost.gnss.weights import code_sigma
from mavpost.log import FlightLog

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class GnssRows:
    """Corrected GPS L1 C/A observations, sorted by (epoch, satellite).

    Attributes (N rows, E epochs):
        t_gps_s: (E,) epoch time tags; start: (E + 1,) first row of each epoch.
        sat: (N,) satellite ids; prev: (N,) row of the same satellite in the previous
            epoch (−1: none, or the epochs are not consecutive).
        pr_m, cp_m: code and phase (phase in metres, clock jumps removed), NaN absent.
        rr_mps: range rate from Doppler (−λ D), m/s, NaN absent.
        rs_e_m: (N, 3) satellite position at transmission, ECEF at transmission.
        vs_e_mps: (N, 3) satellite velocity.
        dts_m: c (δt_sat − TGD); dts_rate_mps: c δṫ_sat.
        iono_m, tropo_m: code delays at the SPP position (phase: −iono).
        el_rad: elevation at the SPP position (NaN where there was none).
        model_sigma_m: 1σ of the slowly varying model errors of the code: broadcast
            orbit/clock (URA) and the residual ionosphere and troposphere
            (:func:`mavpost.gnss.weights.code_sigma` with its default fractions).
        slip: (N,) slip reasons (:class:`~mavpost.gnss.slips.SlipReason` bits).
        clock_jump_epochs: (J,) epoch times where a receiver clock jump was removed.
    """

    t_gps_s: FloatArray
    start: IntArray
    sat: npt.NDArray[np.str_]
    prev: IntArray
    pr_m: FloatArray
    cp_m: FloatArray
    rr_mps: FloatArray
    rs_e_m: FloatArray
    vs_e_mps: FloatArray
    dts_m: FloatArray
    dts_rate_mps: FloatArray
    iono_m: FloatArray
    tropo_m: FloatArray
    el_rad: FloatArray
    model_sigma_m: FloatArray
    slip: npt.NDArray[np.uint8]
    clock_jump_epochs: FloatArray

    def epoch(self, e: int) -> slice:
        """Rows of epoch e."""
        return slice(int(self.start[e]), int(self.start[e + 1]))


def prepare_rows(log: FlightLog, spp: SppResult, elev_mask_deg: float) -> GnssRows:
    """Corrected rows of the log's GPS L1 C/A observations (see the module docstring).

    Args:
        log: the flight log (``gnss_obs``, ``ephemeris``, ``iono``).
        spp: its SPP solution (epoch positions for atmosphere and elevation).
    Raises:
        DataError: no observations, no navigation data, or no SPP position at all.
        elev_mask_deg: rows below this elevation are dropped.
    """
    if log.gnss_obs is None or log.ephemeris is None or len(log.gnss_obs) == 0:
        raise DataError("the log has no GNSS observations or no navigation data; the "
                        "filter needs both (give the RINEX observation and navigation files)")
    obs = log.gnss_obs
    obs = obs[(obs["sat"].str[0] == "G") & (obs["signal"] == "1C")]
    obs = obs.sort_values(["t_gps_s", "sat"], kind="stable").reset_index(drop=True)
    jumps = detect_clock_jumps(obs)
    obs = repair_clock_jumps(obs, jumps)
    slips = detect_slips(obs).reasons
    t = obs["t_gps_s"].to_numpy(np.float64)
    sat = np.asarray(obs["sat"].to_numpy().astype("U3"))
    pr = obs["pr_m"].to_numpy(np.float64)
    eph = log.ephemeris
    rows = select_ephemeris(eph, sat, t)
    st = transmit_states(eph, sat, t, np.where(np.isfinite(pr), pr, 2.2e7), rows=rows)
    tgd = np.nan_to_num(group_delay_s(eph, rows, "1C"), nan=0.0)
    lam = C_MPS / obs["freq_hz"].to_numpy(np.float64)
    # epoch SPP position → elevation, atmosphere
    # (epochs without an SPP solution, e.g. under four satellites, take the position
    # interpolated between their neighbours: it only sets elevation and atmosphere)
    fin = np.all(np.isfinite(spp.r_e_m), axis=1)
    if not fin.any():
        raise DataError("no epoch of the log has a GNSS position (SPP); the filter cannot "
                        "start: check the navigation file covers the observations")
    ep_t = spp.t_gps_s[fin]
    r_rcv = np.stack([np.interp(t, ep_t, spp.r_e_m[fin, i]) for i in range(3)], axis=1)
    good = st.valid & np.isfinite(st.clk_s) & np.all(np.isfinite(r_rcv), axis=1)
    el = np.full(t.size, np.nan)
    iono = np.zeros(t.size)
    tropo = np.zeros(t.size)
    if good.any():
        lat, lon, h = (np.atleast_1d(a) for a in lla_from_ecef(r_rcv[good]))
        d = st.r_e_m[good] - r_rcv[good]
        u = d / np.linalg.norm(d, axis=1)[:, None]
        e_, az = elevation_azimuth_ned(np.einsum("nij,nj->ni", C_ne(lat, lon), u))
        el[good] = e_
        a, b = log.iono.get("gps_alpha"), log.iono.get("gps_beta")
        if a is not None and b is not None:
            iono[good] = klobuchar_delay(np.asarray(a), np.asarray(b), lat, lon, e_, az, t[good])
        tropo[good] = saastamoinen_delay(lat, h, e_, mapping="sin", t_gps_s=t[good])
    ura = eph["accuracy_m"].to_numpy(np.float64)[np.maximum(rows, 0)]
    keep = good & (el >= np.radians(elev_mask_deg))
    idx = np.flatnonzero(keep)
    tk = np.round(t[idx] * 1e3).astype(np.int64)
    uniq, first = np.unique(tk, return_index=True)
    ep_of = np.searchsorted(uniq, tk)
    start = np.concatenate([first, [idx.size]]).astype(np.int64)
    # previous row of the same satellite in the previous epoch
    sat_k = sat[idx]
    order = np.lexsort((ep_of, sat_k))
    prev = np.full(idx.size, -1, dtype=np.int64)
    same = (sat_k[order][1:] == sat_k[order][:-1]) & (np.diff(ep_of[order]) == 1)
    prev[order[1:][same]] = order[:-1][same]
    cp = obs["cp_cyc"].to_numpy(np.float64) * lam
    dop = obs["dop_hz"].to_numpy(np.float64)
    return GnssRows(
        t_gps_s=t[idx][first],
        start=start, sat=sat_k, prev=prev, pr_m=pr[idx], cp_m=cp[idx],
        rr_mps=-dop[idx] * lam[idx], rs_e_m=st.r_e_m[idx], vs_e_mps=st.v_e_mps[idx],
        dts_m=C_MPS * (st.clk_s[idx] - tgd[idx]), dts_rate_mps=C_MPS * st.clk_drift_sps[idx],
        iono_m=iono[idx], tropo_m=tropo[idx], el_rad=el[idx],
        model_sigma_m=code_sigma(el[idx], model="equal", a_m=0.0, ura_m=ura[idx],
                                 iono_m=iono[idx], tropo_m=tropo[idx]),
        slip=np.asarray(slips, dtype=np.uint8)[idx],
        clock_jump_epochs=jumps["t_gps_s"].to_numpy(np.float64))


__all__ = ["GnssRows", "prepare_rows"]
