"""TDCP and Doppler velocity: static stations (v = 0), a synthetic motion, the walk."""

from __future__ import annotations

import numpy as np
import pytest

from mavpost.errors import DataError
from mavpost.formats import ubx
from mavpost.formats.rtklib_pos import read_pos
from mavpost.geo.frames import C_en, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.ephemeris import satellite_states
from mavpost.gnss.obsindex import epoch_index
from mavpost.gnss.tdcp import VelocityConfig, _wls, velocity_doppler, velocity_tdcp
from tests.datapaths import shared_data
from tests.unit.gnss.velocity_data import NYA1_R_E_M, R3040_E_M, nya1, s3040


def _rms(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(v**2, axis=0))


def test_tdcp_static_nya1_is_zero_to_millimetres_per_second() -> None:
    obs, eph, iono = nya1(2.0)
    res = velocity_tdcp(obs, eph, NYA1_R_E_M, iono=iono)
    assert len(res) == 239 and res.ok.mean() > 0.99
    v = res.v_n_mps[res.ok]
    rms = _rms(v)
    assert rms[0] < 2e-3 and rms[1] < 2e-3 and rms[2] < 5e-3
    assert np.abs(v.mean(axis=0)).max() < 1e-3
    assert np.allclose(res.t1_gps_s - res.t0_gps_s, 30.0)
    assert np.allclose(res.t_gps_s, 0.5 * (res.t0_gps_s + res.t1_gps_s))
    # σ model calibrated: unit-weight σ near 1, predicted 1σ near the scatter
    assert 0.6 < np.nanmedian(res.sigma0) < 2.0
    sd = res.table()[["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]].to_numpy()[res.ok]
    ratio = rms / np.sqrt(np.mean(sd**2, axis=0))
    assert (ratio > 0.3).all() and (ratio < 3.0).all()
    # receiver clock drift: a steered NetR9 clock, small and steady
    assert np.nanstd(res.clk_drift_mps) < 0.05


def test_tdcp_static_3040_without_doppler() -> None:
    obs, eph, iono = s3040()
    res = velocity_tdcp(obs, eph, R3040_E_M, iono=iono)
    assert res.ok.sum() >= 115
    rms = _rms(res.v_n_mps[res.ok])
    assert rms.max() < 3e-3


def test_first_order_geometry_would_fail_the_bound() -> None:
    # The exact model uses |r_s1 − r| − |r_s0 − r| (satellite motion and the change of
    # the line of sight).  Projecting the satellite displacement on the first line of
    # sight only leaves errors of metres per 30 s: far outside the 5 mm/s bound above.
    obs, eph, _ = nya1(0.5)
    g = obs[obs["signal"] == "1C"]
    t = np.unique(g["t_gps_s"])[:2]
    sats = sorted(set(g.loc[g["t_gps_s"] == t[0], "sat"]) & set(g.loc[g["t_gps_s"] == t[1], "sat"]))
    s0 = satellite_states(eph, sats, t[0], NYA1_R_E_M)
    s1 = satellite_states(eph, sats, t[1], NYA1_R_E_M, rows=s0.row)
    exact = (np.linalg.norm(s1.r_e_m - NYA1_R_E_M, axis=1)
             - np.linalg.norm(s0.r_e_m - NYA1_R_E_M, axis=1))
    e0 = (s0.r_e_m - NYA1_R_E_M) / np.linalg.norm(s0.r_e_m - NYA1_R_E_M, axis=1)[:, None]
    first_order = np.einsum("ij,ij->i", e0, s1.r_e_m - s0.r_e_m)
    err = exact - first_order
    assert np.ptp(err) / 30.0 > 0.05  # > 5 cm/s, not a common (clock-like) offset


def test_tdcp_recovers_a_synthetic_motion() -> None:
    # Static NYA1 phases plus the exact range change of a receiver moving at a known
    # constant ECEF velocity: TDCP with the moving positions must return it.
    obs, eph, iono = nya1(1.0)
    obs = obs.copy()
    v_n = np.array([12.0, -7.0, 1.5])
    lat, lon, _ = lla_from_ecef(NYA1_R_E_M)
    v_e = C_en(lat, lon) @ v_n
    t = obs["t_gps_s"].to_numpy()
    t0 = t.min()
    r_t = NYA1_R_E_M + np.outer(t - t0, v_e)
    st0 = satellite_states(eph, obs["sat"].to_numpy(), t, NYA1_R_E_M)
    st1 = satellite_states(eph, obs["sat"].to_numpy(), t, r_t, rows=st0.row)
    dr = np.linalg.norm(st1.r_e_m - r_t, axis=1) - np.linalg.norm(st0.r_e_m - NYA1_R_E_M, axis=1)
    lam = C_MPS / obs["freq_hz"].to_numpy()
    obs["cp_cyc"] = obs["cp_cyc"].to_numpy() + dr / lam
    obs["pr_m"] = obs["pr_m"].to_numpy() + dr
    obs["dop_hz"] = np.nan  # (the Doppler test would need the motion too)
    _, t_ep = epoch_index(t)
    r_ep = NYA1_R_E_M + np.outer(t_ep - t0, v_e) + np.array([3.0, -2.0, 4.0])  # SPP-like error
    res = velocity_tdcp(obs, eph, r_ep, iono=iono, t_pos_gps_s=t_ep)
    assert res.ok.mean() > 0.99
    err = (res.v_e_mps[res.ok] - v_e) @ C_en(lat, lon)  # NED at NYA1, like v_n
    assert _rms(err).max() < 5e-3


def test_doppler_velocity_static_nya1() -> None:
    obs, eph, _ = nya1(2.0)
    res = velocity_doppler(obs, eph, NYA1_R_E_M)
    assert res.ok.mean() > 0.99
    rms = _rms(res.v_n_mps[res.ok])
    assert rms[0] < 0.01 and rms[1] < 0.01 and rms[2] < 0.03
    # Sign: the same drift as TDCP (both c·dδt/dt)
    tdcp = velocity_tdcp(obs, eph, NYA1_R_E_M)
    assert np.nanmedian(res.clk_drift_mps) == pytest.approx(np.nanmedian(tdcp.clk_drift_mps),
                                                           abs=0.02)


def test_doppler_sign_flip_is_caught() -> None:
    obs, eph, _ = nya1(0.5)
    flipped = obs.assign(dop_hz=-obs["dop_hz"])
    res = velocity_doppler(flipped, eph, NYA1_R_E_M)
    v = res.v_n_mps[np.all(np.isfinite(res.v_n_mps), axis=1)]
    assert v.size == 0 or np.abs(v).max() > 100.0


def _pos_track(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The RTKLIB track: times, ECEF positions, quality Q and velocity north/east/up."""
    sol = read_pos(path)
    tab = sol.table
    r = sol.r_eb_e()
    v_neu = np.column_stack([tab["vn_mps"], tab["ve_mps"], -tab["vd_mps"]])
    return tab["t_gps_s"].to_numpy(), r, tab["rtklib_q"].to_numpy(), v_neu


def test_tdcp_on_the_walk_against_the_rtk_track() -> None:
    from mavpost.gnss.spp import SppConfig, spp

    lg = ubx.read(shared_data("gnss_imu_walk_0827/gnss_1730.ubx"))
    obs, eph = lg.gnss_obs, lg.ephemeris
    assert obs is not None and eph is not None
    model = GnssModelConfig(systems=("G", "E"), iono="none")
    scfg = SppConfig(model=model)
    first = spp(obs, eph, lg.iono, scfg)
    sp = spp(obs, eph, lg.iono, scfg, r0_e_m=np.nanmedian(first.r_e_m[first.ok], axis=0))
    cfg = VelocityConfig(model=model)
    res = velocity_tdcp(obs, eph, sp.r_e_m, cfg, t_pos_gps_s=sp.t_gps_s, rcv_clk_s=sp.clk_s[:, 0])
    assert res.ok.mean() > 0.95
    t, r, q, _ = _pos_track(str(shared_data("gnss_imu_walk_0827/gnss_1730_sf.pos")))

    def at(tq: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(tq, t, r[:, j]) for j in range(3)], axis=1)

    v_ref_e = (at(res.t1_gps_s) - at(res.t0_gps_s)) / (res.t1_gps_s - res.t0_gps_s)[:, None]
    v_ref_n = np.einsum("kij,kj->ki", res.C_ne, v_ref_e)
    fixed = res.ok & (np.interp(res.t_gps_s, t, q) < 1.01)
    err = res.v_n_mps[fixed] - v_ref_n[fixed]
    rms = _rms(err)
    assert rms[0] < 0.08 and rms[1] < 0.08 and rms[2] < 0.2
    speed = np.linalg.norm(v_ref_n[fixed, :2], axis=1)
    assert np.median(speed) > 0.5  # it is a walk, not a static test


def test_variance_factor_from_uncensored_residuals() -> None:
    # A phase σ model 3× too small: the a-priori 4σ test rejects rows in most intervals,
    # and the factor of what it leaves would be far too small.  The factor from the
    # τ-tested residuals gives the velocity the std(error/σ) of the default model; the
    # solutions (their exclusions) stay those of the a-priori test.
    obs, eph, iono = nya1(2.0)
    small = GnssModelConfig(phase_a_m=0.001, phase_b_m=0.001, phase_rate_mps=0.7e-4)

    def run(model: GnssModelConfig, window: int) -> tuple[int, np.ndarray]:
        res = velocity_tdcp(obs, eph, NYA1_R_E_M,
                            VelocityConfig(model=model, variance_window=window), iono=iono)
        sd = res.table()[["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]].to_numpy()
        return int(res.n_excluded.sum()), (res.v_n_mps[res.ok] / sd[res.ok]).std(axis=0)

    n_def, z_def = run(GnssModelConfig(), 21)
    n_small, z_small = run(small, 21)
    n_apriori, z_apriori = run(small, 0)  # window 0: the a-priori covariance
    assert n_small == n_apriori > 3 * n_def
    assert np.all(np.abs(z_small / z_def - 1.0) < 0.2)
    assert np.all((z_def > 0.7) & (z_def < 1.4)) and np.all(z_apriori > 2.5)


def test_wls_excludes_the_outlier() -> None:
    rng = np.random.default_rng(2)
    k, s = 50, 9
    e = rng.normal(size=(k, s, 3))
    e /= np.linalg.norm(e, axis=2, keepdims=True)
    H = np.concatenate([-e, np.ones((k, s, 1))], axis=2)
    x_true = rng.normal(size=(k, 4))
    sig = np.full((k, s), 0.01)
    y = np.einsum("ksi,ki->ks", H, x_true) + rng.normal(scale=0.01, size=(k, s))
    y[:, 3] += 0.19  # one cycle on slot 3
    excluded = np.zeros((k, s), dtype=bool)
    sol = _wls(H, y, sig, np.ones((k, s), dtype=bool), excluded, 4.0, 4)
    assert excluded[:, 3].all()
    assert excluded.sum() <= k + 3  # rarely a second exclusion
    assert np.abs(sol.x - x_true).max() < 0.05


def test_errors_speak() -> None:
    obs, eph, _ = nya1(0.5)
    with pytest.raises(DataError, match="systems present"):
        velocity_tdcp(obs, eph, NYA1_R_E_M, VelocityConfig(model=GnssModelConfig(systems=("E",))))
    with pytest.raises(DataError, match="values for"):
        velocity_tdcp(obs, eph, np.zeros((5, 3)), t_pos_gps_s=np.zeros(4))
    with pytest.raises(DataError):
        velocity_doppler(obs, None, NYA1_R_E_M)
