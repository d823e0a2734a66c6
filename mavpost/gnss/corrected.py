"""The corrected-observation table: every correction an estimator needs, once, batched.

:func:`corrected_observations` selects the observations of the configured systems and
signals (:class:`~mavpost.gnss.config.GnssModelConfig`, by band and tracking attribute),
attaches the :class:`~mavpost.gnss.obsindex.ObservationIndex` ids and, per row, the
satellite position, velocity and clock at transmission (ECEF at transmission time,
from the pseudorange: no receiver position needed), the broadcast group delay and
range accuracy.  :meth:`CorrectedObs.with_receiver` adds what depends on an
approximate receiver position and clock (e.g. SPP's): elevation/azimuth, ionosphere
(Klobuchar, scaled to the row's frequency) and troposphere, the σ of code, phase and
Doppler, and the TDCP intervals (earlier epoch re-evaluated with the later epoch's
ephemeris record, so an ephemeris change causes no jump).  As in gnss_lib_py's
``add_sv_states``/``corr_pr_m`` stage, nothing here depends on the estimator's state
beyond that approximate position (10 m of position error changes the atmosphere by
less than a millimetre); the per-epoch models (:mod:`~mavpost.gnss.models`) refresh the
geometry from the state on every call.

Per-epoch access without pandas: ``pr_start``/``dop_start``/``iv_start`` are (E + 1,)
offsets into compact arrays of the rows usable by each model, so
:meth:`CorrectedObs.pseudorange_rows` (``doppler_rows``, ``tdcp_rows``) are slices.

Receiver time: observation time tags are receiver time t_r = t + δt_r; the satellite
states use the pseudorange, so they do not depend on δt_r; the receiver position the
models need is the one at GPS time t = t_r − δt_r (``rcv_clock_s`` of the table).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import ConfigError, DataError
from mavpost.geo.frames import C_ne, elevation_azimuth_ned, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.atmosphere import iono_scale, klobuchar_delay, saastamoinen_delay
from mavpost.gnss.config import GnssModelConfig, has_klobuchar
from mavpost.gnss.ephemeris import (
    coverage_error,
    group_delay_s,
    sat_pos_vel_clk,
    select_ephemeris,
    transmit_states,
)
from mavpost.gnss.models import DopplerRows, PseudorangeRows, TdcpRows, range_kernel
from mavpost.gnss.obsindex import ObservationIndex, observation_index
from mavpost.gnss.weights import cn0_sigma_m, elevation_sigma_m
from mavpost.gnss.windup import satellite_axes, sun_position_e
from mavpost.log import GNSS_OBS, require_columns

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

PR_MIN_M, PR_MAX_M = 1.0e7, 5.0e7
"""Plausible pseudoranges of medium-Earth and geostationary orbits, m."""


# --- signal selection ---------------------------------------------------------------


@dataclass(frozen=True)
class SignalChoice:
    """The signals chosen for each system: ``band`` per system, and per row a mask."""

    band: Mapping[str, str]
    keep: BoolArray


def choose_signals(index: ObservationIndex, has_obs: BoolArray, config: GnssModelConfig
                   ) -> SignalChoice:
    """Rows of the chosen signals (see :mod:`~mavpost.gnss.config`).

    Args:
        index: the table's :class:`ObservationIndex`.
        has_obs: (N,) rows with a usable observation.
        config: the model configuration.
    """
    cd = index.codes
    n_sat, n_sig = len(cd.sat_ids), len(cd.signals)
    present = (np.bincount(cd.key[has_obs], minlength=n_sat * n_sig) > 0).reshape(n_sat, n_sig)
    sig_band = np.asarray([s[:1] for s in cd.signals.tolist()])
    sig_attr = np.asarray([s[1:2] for s in cd.signals.tolist()])
    sat_sys = cd.systems
    wanted = np.zeros((n_sat, n_sig), dtype=bool)
    band_of: dict[str, str] = {}
    for s in config.systems:
        in_sys = sat_sys == s
        attrs = config.attributes(s)
        for b in config.bands(s):
            cols = (sig_band == b) & np.isin(sig_attr, list(attrs))
            if not present[np.ix_(in_sys, cols)].any():
                continue
            band_of[s] = b
            # Per satellite the first listed attribute it has on this band.
            taken = np.zeros(n_sat, dtype=bool)
            for a in attrs:
                col = np.flatnonzero((sig_band == b) & (sig_attr == a))
                if col.size == 0:
                    continue
                c = col[0]
                use = in_sys & ~taken & present[:, c]
                wanted[use, c] = True
                taken |= use
            break
    return SignalChoice(band_of, wanted[cd.sat, cd.sig] & has_obs)


# --- atmosphere and σ: the layer's one implementation ---------------------------------


def slant_delays(config: GnssModelConfig, coeffs: Mapping[str, Sequence[float]] | None,
                 r_rx_e_m: FloatArray, u_e: FloatArray, t_gps_s: FloatArray,
                 freq_hz: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Elevation, azimuth, ionosphere and troposphere delay of rows, at a receiver.

    Args:
        config: the model (``iono`` must be resolved: ``"klobuchar"`` or ``"none"``).
        coeffs: broadcast ionosphere coefficients (``gps_alpha``, ``gps_beta``).
        r_rx_e_m: (..., 3) receiver ECEF, m, broadcastable to the rows (e.g. (E, 1, 3)
            for (E, S) rows: one geodetic conversion per receiver position).
        u_e: (..., 3) line of sight receiver → satellite, ECEF (any length).
        t_gps_s: (...) times, GPS s; freq_hz: (...) carrier of each row, Hz.
    Returns:
        el, az (rad), iono (m, group delay at the row's frequency; the phase advances
        by the same amount), tropo (m); shape (...).
    """
    shape = np.shape(t_gps_s)
    r = np.asarray(r_rx_e_m, dtype=np.float64)
    lead = r.shape[:-1]  # broadcastable to shape: positions computed once per receiver
    la, lo, hh = (np.atleast_1d(a).reshape(lead) for a in lla_from_ecef(r.reshape(-1, 3)))
    cne = C_ne(la.ravel(), lo.ravel()).reshape((*lead, 3, 3))
    u = np.asarray(u_e, dtype=np.float64)
    el, az = (np.broadcast_to(a, shape).reshape(-1) for a in elevation_azimuth_ned(
        (cne @ u[..., None])[..., 0]))
    lat, lon, h = (np.broadcast_to(a, shape).reshape(-1) for a in (la, lo, hh))
    t = np.asarray(t_gps_s, dtype=np.float64).reshape(-1)
    f = np.broadcast_to(np.asarray(freq_hz, dtype=np.float64), shape).reshape(-1)
    iono = np.zeros(t.size)
    if config.iono == "klobuchar" and has_klobuchar(coeffs):
        assert coeffs is not None
        scale = np.where(np.isfinite(f) & (f > 0), iono_scale(np.where(f > 0, f, 1.0)), 1.0)
        iono = klobuchar_delay(coeffs["gps_alpha"], coeffs["gps_beta"], lat, lon, el, az,
                               t) * scale
    tropo = np.zeros(t.size)
    if config.tropo == "saastamoinen":
        tropo = saastamoinen_delay(lat, h, el, config.humidity, mapping=config.tropo_mapping,
                                   t_gps_s=t)
    return (np.array(el).reshape(shape), np.array(az).reshape(shape),
            np.array(iono).reshape(shape), np.array(tropo).reshape(shape))


def _el_term(el: npt.ArrayLike, a: float, b: npt.ArrayLike) -> FloatArray:
    """Variance a² + b²/sin²el of the elevation model (:mod:`~mavpost.gnss.weights`)."""
    return np.asarray(elevation_sigma_m(el, a, b) ** 2)


def code_sigma_m(config: GnssModelConfig, el_rad: npt.ArrayLike, *,
                 orbit_m: npt.ArrayLike = 0.0, cn0_dbhz: npt.ArrayLike | None = None,
                 iono_m: npt.ArrayLike = 0.0, tropo_m: npt.ArrayLike = 0.0) -> FloatArray:
    """1σ of a pseudorange, m (the code σ model of :mod:`~mavpost.gnss.config`).

    ``orbit_m``: broadcast orbit + clock error of the row (SISRE or scaled URA)."""
    if config.code_sigma == "equal":
        s2 = np.full(np.shape(el_rad), config.code_a_m ** 2)
    else:
        s2 = _el_term(el_rad, config.code_a_m, config.code_b_m)
        if config.code_sigma == "cn0" and cn0_dbhz is not None:
            c2 = cn0_sigma_m(cn0_dbhz) ** 2 + config.code_a_m ** 2
            s2 = np.where(np.isfinite(c2), c2, s2)
    o = np.nan_to_num(np.asarray(orbit_m, dtype=np.float64))
    i = config.iono_frac * np.asarray(iono_m, dtype=np.float64)
    t = config.tropo_frac * np.asarray(tropo_m, dtype=np.float64)
    return np.asarray(np.sqrt(s2 + o * o + i * i + t * t))


def phase_sigma_m(config: GnssModelConfig, el_rad: npt.ArrayLike) -> FloatArray:
    """1σ of one carrier phase (as a range), m."""
    return np.asarray(np.sqrt(_el_term(el_rad, config.phase_a_m, config.phase_b_m)))


def tdcp_rate_sigma_m(config: GnssModelConfig, el1_rad: npt.ArrayLike, dt_s: npt.ArrayLike,
                      d_iono_m: npt.ArrayLike = 0.0, d_tropo_m: npt.ArrayLike = 0.0
                      ) -> FloatArray:
    """The unmodelled change of the phase range over an interval (1σ, m).

    Three slowly varying parts, so consecutive intervals of a satellite share them
    (unlike the phase noise):

    * ``phase_rate_mps`` · Δt / sin el: multipath, orbit and other slow errors;
    * ``iono_frac`` · ΔI and ``tropo_frac`` · ΔT, with ΔI, ΔT the applied models' own
      change over the interval (``d_iono_m``, ``d_tropo_m``): the residual atmosphere
      is a share of each model (see :class:`~mavpost.gnss.config.GnssModelConfig`),
      so the same share of the model's change is left in the time difference — the
      fast change of the slant delays of low satellites, mapped through 1/sin el.
    """
    rate = _el_term(el1_rad, 0.0, config.phase_rate_mps * np.asarray(dt_s, dtype=np.float64))
    di = config.iono_frac * np.nan_to_num(np.asarray(d_iono_m, dtype=np.float64))
    dtr = config.tropo_frac * np.nan_to_num(np.asarray(d_tropo_m, dtype=np.float64))
    return np.asarray(np.sqrt(rate + di * di + dtr * dtr))


def tdcp_sigma_m(config: GnssModelConfig, el0_rad: npt.ArrayLike, el1_rad: npt.ArrayLike,
                 dt_s: npt.ArrayLike, d_iono_m: npt.ArrayLike = 0.0,
                 d_tropo_m: npt.ArrayLike = 0.0) -> FloatArray:
    """1σ of a TDCP observation λ(Φ₁ − Φ₀), m: both phases and the unmodelled change
    (:func:`tdcp_rate_sigma_m`)."""
    return np.asarray(np.sqrt(phase_sigma_m(config, el0_rad) ** 2
                              + phase_sigma_m(config, el1_rad) ** 2
                              + tdcp_rate_sigma_m(config, el1_rad, dt_s, d_iono_m,
                                                  d_tropo_m) ** 2))


def doppler_sigma_mps(config: GnssModelConfig, el_rad: npt.ArrayLike) -> FloatArray:
    """1σ of a range rate −λD, m/s."""
    return np.asarray(np.sqrt(_el_term(el_rad, config.doppler_a_mps, config.doppler_b_mps)))


# --- the table -----------------------------------------------------------------------


def _offsets(epoch: IntArray, n_ep: int) -> IntArray:
    """(E + 1,) start of each epoch's rows in an epoch-sorted array."""
    return np.searchsorted(epoch, np.arange(n_ep + 1)).astype(np.int64)


@dataclass(frozen=True)
class CorrectedObs:
    """Selected observations with their corrections, one row per (epoch, satellite).

    Rows are sorted by epoch, then satellite; M rows, E epochs (those of the index).

    Attributes:
        config: the model configuration (ionosphere resolved).
        coeffs: the broadcast ionosphere coefficients used.
        index: the :class:`ObservationIndex` of the source table.
        row: (M,) row position in the source observation table.
        epoch: (M,) epoch id; sat: (M,) satellite code (``index.codes.sat_ids``);
        sys: (M,) index of the system in ``config.systems``; signal: (M,) signal name.
        t_rx_s: (M,) receiver time tag, GPS s.
        pr_m, cp_cyc, dop_hz, cn0_dbhz, freq_hz, lam_m: (M,) observations (NaN absent).
        eph_row: (M,) ephemeris record (−1 none); r_s_e_m, v_s_e_mps: (M, 3) satellite
            at transmission, ECEF at transmission; clk_s, clk_drift_sps: (M,) satellite
            clock (relativistic term included); tgd_s: (M,) group delay of the signal;
            ura_m: (M,) broadcast accuracy; orbit_sigma_m: (M,) the σ model's orbit term.
        slip: (M,) slip bits of the row; prev: (M,) table row of the previous epoch of
            the same track (−1: the row starts a track).
        r_rx_e_m: (E, 3) receiver (antenna) position the receiver-dependent columns
            were computed at (NaN: not yet); rcv_clock_s: (E,) receiver clock, s.
        el_rad, az_rad, iono_m, tropo_m, sigma_pr_m, sigma_cp_m, sigma_dop_mps: (M,)
            at that receiver (NaN before :meth:`with_receiver`).
        band: the band used per system.
        n_no_ephemeris: rows without a valid ephemeris (not in the table).
    """

    config: GnssModelConfig
    coeffs: Mapping[str, Sequence[float]]
    index: ObservationIndex
    row: IntArray
    epoch: IntArray
    sat: IntArray
    sys: IntArray
    signal: npt.NDArray[np.str_]
    t_rx_s: FloatArray
    pr_m: FloatArray
    cp_cyc: FloatArray
    dop_hz: FloatArray
    cn0_dbhz: FloatArray
    freq_hz: FloatArray
    lam_m: FloatArray
    eph_row: IntArray
    r_s_e_m: FloatArray
    v_s_e_mps: FloatArray
    clk_s: FloatArray
    clk_drift_sps: FloatArray
    tgd_s: FloatArray
    ura_m: FloatArray
    orbit_sigma_m: FloatArray
    slip: npt.NDArray[np.uint8]
    prev: IntArray
    band: Mapping[str, str]
    n_no_ephemeris: int
    eph: pd.DataFrame = field(repr=False)
    r_rx_e_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    rcv_clock_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    el_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    az_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    iono_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    tropo_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    sigma_pr_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    sigma_cp_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    sigma_dop_mps: FloatArray = field(default_factory=lambda: np.zeros(0))
    pr_idx: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    pr_start: IntArray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    dop_idx: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    dop_start: IntArray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    iv: TdcpRows | None = None
    iv_start: IntArray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    pr: PseudorangeRows | None = None
    dop: DopplerRows | None = None

    def __len__(self) -> int:
        return len(self.row)

    @property
    def n_epochs(self) -> int:
        """Number of epochs E."""
        return self.index.n_epochs

    @property
    def t_epoch_s(self) -> FloatArray:
        """(E,) epoch time tags (receiver time), GPS s."""
        return self.index.t_epoch_s

    @property
    def ep_start(self) -> IntArray:
        """(E + 1,) start of each epoch's rows in the table."""
        return _offsets(self.epoch, self.n_epochs)

    @property
    def sat_ids(self) -> npt.NDArray[np.str_]:
        """(M,) satellite id strings."""
        return self.index.codes.sat_ids[self.sat]

    @property
    def dts_code_m(self) -> FloatArray:
        """(M,) c (δt_s − TGD): the satellite clock of the code, m."""
        return C_MPS * (self.clk_s - self.tgd_s)

    @property
    def has_receiver(self) -> bool:
        """True once :meth:`with_receiver` filled the receiver-dependent columns."""
        return self.el_rad.size == len(self.row)

    def usable_pr(self) -> BoolArray:
        """(M,) rows a pseudorange model can use (above the mask when known)."""
        ok = np.isfinite(self.pr_m) & np.all(np.isfinite(self.r_s_e_m), axis=1)
        ok &= np.isfinite(self.clk_s)
        if self.has_receiver:
            ok &= ~(self.el_rad < np.deg2rad(self.config.elev_mask_deg))
        return ok

    # --- the receiver-dependent part ------------------------------------------------

    def with_receiver(self, r_rx_e_m: npt.ArrayLike, rcv_clock_s: npt.ArrayLike = 0.0
                      ) -> CorrectedObs:
        """The table with elevation, atmosphere, σ and TDCP intervals at a receiver.

        Args:
            r_rx_e_m: (3,) or (E, 3) approximate antenna ECEF per epoch, m (NaN rows:
                those epochs get NaN columns and no usable rows).
            rcv_clock_s: scalar or (E,) receiver clock offset δt_r (receiver − GPS), s
                (e.g. SPP's): used for rows without a pseudorange and stored as the
                log's one receiver clock.
        """
        n_ep = self.n_epochs
        r_ep = np.broadcast_to(np.asarray(r_rx_e_m, dtype=np.float64), (n_ep, 3)).copy()
        clk_ep = np.broadcast_to(np.asarray(rcv_clock_s, dtype=np.float64), (n_ep,)).copy()
        clk_ep = np.where(np.isfinite(clk_ep), clk_ep, 0.0)
        r = r_ep[self.epoch]
        ok = np.all(np.isfinite(r), axis=1)
        rs, vs, clk, drift = (self.r_s_e_m.copy(), self.v_s_e_mps.copy(), self.clk_s.copy(),
                              self.clk_drift_sps.copy())
        need = ok & ~np.all(np.isfinite(rs), axis=1) & (self.eph_row >= 0)
        if need.any():  # rows without a pseudorange: light time from the receiver
            st = _light_time_states(self.eph, self.eph_row[need], self.t_rx_s[need],
                                    r[need], clk_ep[self.epoch[need]])
            rs[need], vs[need], clk[need], drift[need] = (st[0], st[1], st[2], st[3])
        los = rs - np.where(ok[:, None], r, 0.0)
        el, az, iono, tropo = slant_delays(self.config, self.coeffs, np.where(
            ok[:, None], r, [6378137.0, 0.0, 0.0]), los, self.t_rx_s, self.freq_hz)
        nan = ~ok
        for a in (el, az, iono, tropo):
            a[nan] = np.nan
        cfg = self.config
        s_pr = code_sigma_m(cfg, el, orbit_m=self.orbit_sigma_m, cn0_dbhz=self.cn0_dbhz,
                            iono_m=iono, tropo_m=tropo)
        s_cp = phase_sigma_m(cfg, el)
        s_dop = doppler_sigma_mps(cfg, el)
        out = replace(self, r_s_e_m=rs, v_s_e_mps=vs, clk_s=clk, clk_drift_sps=drift,
                      r_rx_e_m=r_ep, rcv_clock_s=clk_ep, el_rad=el, az_rad=az, iono_m=iono,
                      tropo_m=tropo, sigma_pr_m=s_pr, sigma_cp_m=s_cp, sigma_dop_mps=s_dop)
        return out._with_access()

    def _with_access(self) -> CorrectedObs:
        """Precomputed per-epoch slices of the rows each model can use."""
        n_ep = self.n_epochs
        mask = np.deg2rad(self.config.elev_mask_deg)
        above = self.el_rad >= mask
        states = np.all(np.isfinite(self.r_s_e_m), axis=1) & np.isfinite(self.clk_s)
        pr_idx = np.flatnonzero(self.usable_pr() & above)
        dop_ok = states & above & np.isfinite(self.dop_hz) & np.isfinite(self.lam_m)
        dop_idx = np.flatnonzero(dop_ok)
        # TDCP intervals: the row and its track predecessor, both above the mask.
        cur = np.flatnonzero((self.prev >= 0) & states & above & np.isfinite(self.cp_cyc))
        prv = self.prev[cur]
        cur = cur[above[prv] & np.isfinite(self.cp_cyc[prv])]
        prv = self.prev[cur]
        iv = self._intervals(cur, prv)
        keep = np.isfinite(iv.z_m) & np.isfinite(iv.ddts_m) & np.all(
            np.isfinite(iv.r_s0_e_m), axis=1)
        iv = TdcpRows(*(getattr(iv, f)[keep] for f in TdcpRows.__dataclass_fields__))
        c3 = np.ascontiguousarray
        i = pr_idx
        pr = PseudorangeRows(row=i.astype(np.int64), sat=self.sat[i], sys=self.sys[i],
                             pr_m=self.pr_m[i], r_s_e_m=c3(self.r_s_e_m[i]),
                             dts_m=self.dts_code_m[i], delay_m=self.iono_m[i] + self.tropo_m[i],
                             sigma_m=self.sigma_pr_m[i])
        i = dop_idx
        dop = DopplerRows(row=i.astype(np.int64), sat=self.sat[i], sys=self.sys[i],
                          z_mps=-self.lam_m[i] * self.dop_hz[i], r_s_e_m=c3(self.r_s_e_m[i]),
                          v_s_e_mps=c3(self.v_s_e_mps[i]),
                          dts_rate_mps=C_MPS * self.clk_drift_sps[i],
                          sigma_mps=self.sigma_dop_mps[i])
        return replace(self, pr_idx=pr_idx.astype(np.int64),
                       pr_start=_offsets(self.epoch[pr_idx], n_ep),
                       dop_idx=dop_idx.astype(np.int64),
                       dop_start=_offsets(self.epoch[dop_idx], n_ep), iv=iv,
                       iv_start=_offsets(self.epoch[iv.row1], n_ep), pr=pr, dop=dop)

    def _intervals(self, cur: IntArray, prv: IntArray) -> TdcpRows:
        """TDCP rows of the intervals prv → cur (earlier end with the later record)."""
        r0 = self.r_rx_e_m[self.epoch[prv]]
        same = self.eph_row[prv] == self.eph_row[cur]
        rs0 = self.r_s_e_m[prv].copy()
        clk0 = self.clk_s[prv].copy()
        if (~same).any():
            d = ~same
            st = _light_time_states(self.eph, self.eph_row[cur[d]], self.t_rx_s[prv[d]], r0[d],
                                    self.rcv_clock_s[self.epoch[prv[d]]],
                                    pr_m=self.pr_m[prv[d]])
            rs0[d], clk0[d] = st[0], st[2]
        z = (self.cp_cyc[cur] - self.cp_cyc[prv]) * self.lam_m[cur]
        ddelay = (self.tropo_m[cur] - self.tropo_m[prv]) - (self.iono_m[cur] - self.iono_m[prv])
        dt = self.t_rx_s[cur] - self.t_rx_s[prv]
        sig = tdcp_sigma_m(self.config, self.el_rad[prv], self.el_rad[cur], dt,
                           self.iono_m[cur] - self.iono_m[prv],
                           self.tropo_m[cur] - self.tropo_m[prv])
        c3 = np.ascontiguousarray
        rs1 = self.r_s_e_m[cur]
        ok0 = np.all(np.isfinite(rs0), axis=1)
        ok1 = np.all(np.isfinite(rs1), axis=1)
        xs0, ys0 = satellite_axes(np.where(ok0[:, None], rs0, 2.6e7),
                                  sun_position_e(self.t_rx_s[prv]))
        xs1, ys1 = satellite_axes(np.where(ok1[:, None], rs1, 2.6e7),
                                  sun_position_e(self.t_rx_s[cur]))
        return TdcpRows(row0=prv.astype(np.int64), row1=cur.astype(np.int64),
                        sat=self.sat[cur], sys=self.sys[cur], z_m=z, r_s0_e_m=c3(rs0),
                        r_s1_e_m=c3(rs1), ddts_m=C_MPS * (self.clk_s[cur] - clk0),
                        ddelay_m=ddelay, sigma_m=sig, lam_m=self.lam_m[cur],
                        x_s0_e=c3(xs0), y_s0_e=c3(ys0), x_s1_e=c3(xs1), y_s1_e=c3(ys1))

    def satellite_states_of(self, i: IntArray, pr_m: FloatArray
                            ) -> tuple[FloatArray, FloatArray]:
        """(n, 3) satellite positions (ECEF at transmission) and (n,) clocks of table
        rows ``i`` with the transmission time from the pseudoranges ``pr_m`` (e.g. a
        hypothesis about a receiver clock step)."""
        st = _light_time_states(self.eph, self.eph_row[i], self.t_rx_s[i],
                                self.r_rx_e_m[self.epoch[i]], self.rcv_clock_s[self.epoch[i]],
                                pr_m=pr_m)
        return st[0], st[2]

    # --- per-epoch access -------------------------------------------------------------

    def _need_receiver(self) -> None:
        if not self.has_receiver:
            raise DataError("the corrected observations have no receiver position yet: "
                            "compute an approximate position first (e.g. SPP)")

    def pseudorange_rows(self, e: int) -> PseudorangeRows:
        """The pseudorange rows of epoch ``e`` (above the mask, valid ephemeris): views
        into the compact arrays :attr:`pr` (no copy)."""
        self._need_receiver()
        assert self.pr is not None
        a, b = int(self.pr_start[e]), int(self.pr_start[e + 1])
        return PseudorangeRows(*(getattr(self.pr, f)[a:b] for f in _PR_FIELDS))

    def doppler_rows(self, e: int) -> DopplerRows:
        """The range-rate rows (z = −λD) of epoch ``e`` (views into :attr:`dop`)."""
        self._need_receiver()
        assert self.dop is not None
        a, b = int(self.dop_start[e]), int(self.dop_start[e + 1])
        return DopplerRows(*(getattr(self.dop, f)[a:b] for f in _DOP_FIELDS))

    def tdcp_rows(self, e: int) -> TdcpRows:
        """The TDCP rows of the interval ending at epoch ``e`` (from epoch e − 1; views
        into :attr:`iv`)."""
        self._need_receiver()
        assert self.iv is not None
        a, b = int(self.iv_start[e]), int(self.iv_start[e + 1])
        return TdcpRows(*(getattr(self.iv, f)[a:b] for f in _TDCP_FIELDS))

    def satellites_per_system(self, used: BoolArray | None = None) -> dict[str, int]:
        """Distinct satellites per system among the rows (or the ``used`` ones)."""
        m = np.ones(len(self.row), dtype=bool) if used is None else used
        out = {}
        for i, s in enumerate(self.config.systems):
            out[s] = int(np.unique(self.sat[m & (self.sys == i)]).size)
        return out


_PR_FIELDS = tuple(PseudorangeRows.__dataclass_fields__)
_DOP_FIELDS = tuple(DopplerRows.__dataclass_fields__)
_TDCP_FIELDS = tuple(TdcpRows.__dataclass_fields__)


def _light_time_states(eph: pd.DataFrame, rows: IntArray, t_rx: FloatArray, r_rx: FloatArray,
                       clk_rx: FloatArray, pr_m: FloatArray | None = None
                       ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Satellite states at transmission (ECEF at transmission) of given records.

    From the pseudorange where it is finite (t_tx = t_rx − P/c − δt_s, as
    :func:`~mavpost.gnss.ephemeris.transmit_states`), else from the light time to the
    receiver r_rx at GPS time t_rx − clk_rx (ρ with the Sagnac term)."""
    p = np.full(t_rx.size, np.nan) if pr_m is None else pr_m
    has = np.isfinite(p)
    t_sv = np.where(has, t_rx - np.where(has, p, 0.0) / C_MPS, t_rx - clk_rx - 0.075)
    for _ in range(3):
        st = sat_pos_vel_clk(eph, rows, t_sv)
        rho, _ = range_kernel(np.ascontiguousarray(np.nan_to_num(st.r_e_m)),
                              np.ascontiguousarray(r_rx, dtype=np.float64))
        t_geo = t_rx - clk_rx - np.where(np.isfinite(rho), rho, 2.2e7) / C_MPS
        t_code = t_rx - np.where(has, p, 0.0) / C_MPS - np.nan_to_num(st.clk_s)
        t_sv = np.where(has, t_code, t_geo)
    st = sat_pos_vel_clk(eph, rows, t_sv)
    return st.r_e_m, st.v_e_mps, st.clk_s, st.clk_drift_sps


def corrected_observations(
    obs: pd.DataFrame,
    eph: pd.DataFrame | None,
    coeffs: Mapping[str, Sequence[float]] | None = None,
    config: GnssModelConfig | None = None,
    *,
    index: ObservationIndex | None = None,
    slip_reasons: npt.ArrayLike | None = None,
    source: str = "",
) -> CorrectedObs:
    """The corrected-observation table of ``obs`` (see the module docstring).

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` observations.
        eph: :data:`~mavpost.log.EPHEMERIS` broadcast ephemerides.
        coeffs: broadcast ionosphere coefficients (``gps_alpha``, ``gps_beta``).
        config: :class:`GnssModelConfig`; ``iono="auto"`` is resolved here.
        index: the :class:`ObservationIndex` of ``obs`` (computed when None, with
            ``slip_reasons`` breaking its tracks).
        source: file name(s) for messages.
    Raises:
        DataError: no observation of the chosen systems and signals, or no valid
            ephemeris for any of them.
    """
    cfg, _ = (config or GnssModelConfig()).resolve_iono(coeffs)
    require_columns(obs, GNSS_OBS, "gnss_obs")
    idx = index if index is not None else observation_index(obs, slip_reasons)
    pr = obs["pr_m"].to_numpy(dtype=np.float64)
    cp = obs["cp_cyc"].to_numpy(dtype=np.float64)
    dop = obs["dop_hz"].to_numpy(dtype=np.float64)
    cn0 = obs["cn0_dbhz"].to_numpy(dtype=np.float64)
    pr_ok = np.isfinite(pr) & (pr > PR_MIN_M) & (pr < PR_MAX_M)
    has = pr_ok | np.isfinite(cp) | np.isfinite(dop)
    if cfg.min_cn0_dbhz > 0:
        has &= ~(cn0 < cfg.min_cn0_dbhz)
    choice = choose_signals(idx, has, cfg)
    if not choice.band:
        have = "".join(sorted(set(idx.codes.systems.tolist())))
        want = ", ".join(f"{s}: bands {cfg.bands(s)}" for s in cfg.systems)
        raise DataError(f"no observations of the chosen systems {''.join(cfg.systems)} "
                        f"on their signals ({want}) in {source or 'the observations'} "
                        f"(systems present: {have}); choose other systems")
    sel = np.flatnonzero(choice.keep)
    # One row per (epoch, satellite): sort, drop duplicates (files merged twice).
    sel = sel[np.lexsort((sel, idx.codes.sat[sel], idx.epoch[sel]))]
    dup = np.zeros(sel.size, dtype=bool)
    dup[1:] = (idx.epoch[sel[1:]] == idx.epoch[sel[:-1]]) & (
        idx.codes.sat[sel[1:]] == idx.codes.sat[sel[:-1]])
    sel = sel[~dup]
    sat_str = idx.codes.sat_ids[idx.codes.sat[sel]]
    t = obs["t_gps_s"].to_numpy(dtype=np.float64)[sel]
    if eph is None or len(eph) == 0:
        raise coverage_error(eph, sat_str, t, source)
    rows = select_ephemeris(eph, sat_str, t, galileo=cfg.galileo)
    good = rows >= 0
    if not good.any():
        raise coverage_error(eph, sat_str, t, source)
    n_noeph = int((~good & pr_ok[sel]).sum())
    sel, rows, t, sat_str = sel[good], rows[good], t[good], sat_str[good]
    prs = np.where(pr_ok[sel], pr[sel], np.nan)
    st = transmit_states(eph, sat_str, t, np.where(np.isfinite(prs), prs, 7.0e7), rows=rows)
    no_pr = ~np.isfinite(prs)
    r_s, v_s = st.r_e_m.copy(), st.v_e_mps.copy()
    r_s[no_pr], v_s[no_pr] = np.nan, np.nan
    clk, drift = st.clk_s.copy(), st.clk_drift_sps.copy()
    clk[no_pr], drift[no_pr] = np.nan, np.nan
    signal = idx.codes.signals[idx.codes.sig[sel]]
    tgd = np.zeros(sel.size)
    for g in np.unique(signal):
        m = signal == g
        try:
            tgd[m] = np.nan_to_num(group_delay_s(eph, rows[m], str(g)))
        except ValueError as err:  # the config admits only bands with a group delay
            raise ConfigError(f"signal {g}: {err}") from err
    sysc = sat_str.astype("U1")
    sys_i = np.full(sel.size, -1, dtype=np.int64)
    orbit = np.zeros(sel.size)
    ura = eph["accuracy_m"].to_numpy(dtype=np.float64)[rows]
    for i, s in enumerate(cfg.systems):
        m = sysc == s
        sys_i[m] = i
        orbit[m] = cfg.ura_scale * ura[m] if cfg.ura_scale > 0 else cfg.sisre(s)
    freq = obs["freq_hz"].to_numpy(dtype=np.float64)[sel]
    lam = np.where(freq > 0, C_MPS / np.where(freq > 0, freq, 1.0), np.nan)
    # Track predecessors inside the table.
    pos_of = np.full(len(obs), -1, dtype=np.int64)
    pos_of[sel] = np.arange(sel.size)
    p_src = idx.prev[sel]
    prev = np.where(p_src >= 0, pos_of[np.maximum(p_src, 0)], -1)
    return CorrectedObs(
        config=cfg, coeffs=dict(coeffs or {}), index=idx, row=sel.astype(np.int64),
        epoch=idx.epoch[sel], sat=idx.codes.sat[sel], sys=sys_i, signal=signal, t_rx_s=t,
        pr_m=prs, cp_cyc=cp[sel], dop_hz=dop[sel], cn0_dbhz=cn0[sel], freq_hz=freq,
        lam_m=lam, eph_row=rows, r_s_e_m=r_s, v_s_e_mps=v_s, clk_s=clk,
        clk_drift_sps=drift, tgd_s=tgd, ura_m=ura, orbit_sigma_m=orbit,
        slip=idx.slip[sel], prev=prev, band=dict(choice.band), n_no_ephemeris=n_noeph,
        eph=eph)
