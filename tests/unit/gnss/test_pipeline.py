"""GNSS-only solution: TDCP interval velocities → epoch velocities, on a synthetic
motion and on the sample flight (60° turns at 4 Hz, slips, four-satellite epochs)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mavpost.demo import load_sample_flight
from mavpost.evaluate.errors import VEL_ERR, nav_errors
from mavpost.gnss.pipeline import GnssConfig, gnss_solution, velocity_at_epochs
from mavpost.gnss.slips import SlipConfig, SlipReason, detect_slips
from mavpost.gnss.spp import spp_log
from mavpost.gnss.tdcp import VelocityResult, velocity_tdcp
from mavpost.log import LLI_LOSS_OF_LOCK, FlightLog, NavSolution


def _interval_result(t_ep: np.ndarray, r_n: np.ndarray, ok: np.ndarray) -> VelocityResult:
    """A TDCP result holding the exact mean velocities of a motion r_n(t_ep) (NED = ECEF)."""
    k = t_ep.size - 1
    dt = np.diff(t_ep)
    v = np.diff(r_n, axis=0) / dt[:, None]
    v[~ok] = np.nan
    cov = np.tile(np.eye(4) * 1e-4, (k, 1, 1))
    return VelocityResult(
        method="tdcp", t_gps_s=0.5 * (t_ep[1:] + t_ep[:-1]), t0_gps_s=t_ep[:-1],
        t1_gps_s=t_ep[1:], v_e_mps=v, v_n_mps=v, clk_drift_mps=np.zeros(k), cov_e=cov,
        n_used=np.where(ok, 5, 0).astype(np.int64), n_excluded=np.zeros(k, dtype=np.int64),
        sigma0=np.ones(k), ok=ok, dof=np.ones(k, dtype=np.int64),
        clock_jump_ms=np.zeros(k, dtype=np.int64), residuals=pd.DataFrame(),
        C_ne=np.tile(np.eye(3), (k, 1, 1)))


def test_epoch_velocity_needs_both_intervals() -> None:
    # Constant acceleration (a 60° turn's 17 m/s²): the mean of the two adjacent interval
    # velocities is exact; one interval alone is a·Δt/2 = 2.1 m/s off, so such epochs
    # (next to an interval without a solution) get no velocity.
    t = 1.4e9 + 0.25 * np.arange(12)
    a = np.array([17.0, -3.0, 0.5])
    v0 = np.array([25.0, 0.0, 0.0])
    tau = t - t[0]
    r = np.outer(tau, v0) + 0.5 * np.outer(tau**2, a)
    ok = np.ones(t.size - 1, dtype=bool)
    ok[5] = False  # e.g. a flagged slip leaves three satellites in interval 5
    v_n, sd, drift, n_sat = velocity_at_epochs(_interval_result(t, r, ok), t)
    v_true = v0 + np.outer(tau, a)
    one_sided = np.zeros(t.size, dtype=bool)
    one_sided[[0, 5, 6, t.size - 1]] = True
    assert np.isnan(v_n[one_sided]).all() and np.isnan(sd[one_sided]).all()
    assert np.isnan(drift[one_sided]).all() and (n_sat[one_sided] == 0).all()
    np.testing.assert_allclose(v_n[~one_sided], v_true[~one_sided], atol=1e-9)
    assert np.isfinite(sd[~one_sided]).all() and (n_sat[~one_sided] == 5).all()


@pytest.fixture(scope="module")
def flight() -> tuple[FlightLog, NavSolution, VelocityResult]:
    log = load_sample_flight()
    assert log.gnss_obs is not None and log.reference is not None
    cfg = GnssConfig()
    sol = gnss_solution(log, cfg)
    # the pipeline's own TDCP run (on the SPP positions), for the interval-level checks
    pos = spp_log(log, cfg.spp)
    vel = velocity_tdcp(log.gnss_obs, log.ephemeris, pos.r_e_m, cfg.velocity_config(),
                        iono=log.iono, t_pos_gps_s=pos.t_gps_s)
    return log, sol, vel


def test_sample_flight_velocity_has_no_turn_outliers(
        flight: tuple[FlightLog, NavSolution, VelocityResult]) -> None:
    # Four-satellite epochs in the 60° and 45° turns, next to intervals that lost a
    # satellite (re-acquisition, or the LLI-flagged slips of G08 and G10), used to take
    # one interval's mean velocity: 1–2.3 m/s off.  Now they have none, and what is left
    # is the geometry's noise (decimetres at four satellites).
    log, sol, vel = flight
    assert log.reference is not None
    err = nav_errors(sol, log.reference, lever_arm_ba_b_m=log.meta.lever_arm_ba_b_m)
    dv = err[VEL_ERR].to_numpy()
    ok = np.all(np.isfinite(dv), axis=1)
    assert ok.sum() > 2700
    assert np.abs(dv[ok]).max() < 1.0
    assert np.median(np.abs(dv[ok]), axis=0).max() < 0.03
    # every epoch at an end of an interval without a solution has no velocity
    t = sol.table["t_gps_s"].to_numpy()
    bad_ends = np.concatenate([vel.t0_gps_s[~vel.ok], vel.t1_gps_s[~vel.ok]])
    at_bad = np.isin(np.round(t * 4), np.round(bad_ends * 4))
    assert at_bad.sum() > 100
    assert np.isnan(sol.table["vn_mps"].to_numpy()[at_bad]).all()
    assert (sol.table["vel_n_sat"].to_numpy()[at_bad] == 0).all()


def test_sample_flight_lli_slips_never_enter_an_interval(
        flight: tuple[FlightLog, NavSolution, VelocityResult]) -> None:
    log, _, vel = flight
    assert log.gnss_obs is not None
    lli_rows = np.flatnonzero((log.gnss_obs["lli"].to_numpy() & LLI_LOSS_OF_LOCK) != 0)
    assert lli_rows.size > 100
    assert not np.isin(vel.residuals["row"].to_numpy(), lli_rows).any()
    # intervals without a solution report no residuals (not the numbers of a
    # singular system)
    res = vel.residuals
    unsolved = np.isin(np.round(res["t1_gps_s"].to_numpy() * 4),
                       np.round(vel.t1_gps_s[vel.n_used == 0] * 4))
    assert unsolved.sum() > 100
    assert np.isnan(res["resid_m"].to_numpy()[unsolved]).all()


def test_doppler_test_catches_single_cycle_slips_in_the_sample_flight() -> None:
    # 4 Hz, Doppler noise 0.05 m/s: the Doppler–phase residual is ~1 cm, so a slip of
    # one cycle (19 cm) stands out — unless the threshold's floor is a whole cycle.
    log = load_sample_flight()
    obs = log.gnss_obs
    assert obs is not None
    obs = obs.assign(lli=np.zeros(len(obs), dtype=np.uint8))
    cfg = SlipConfig(geometry_free=False)
    clean = detect_slips(obs, cfg)
    rng = np.random.default_rng(7)
    sat = obs["sat"].to_numpy()
    t = obs["t_gps_s"].to_numpy()
    # epochs with four or more tested satellites (what TDCP can use; with two, the
    # common-mode removal splits a slip between both)
    n_tested = pd.Series(clean.tested).groupby(np.round(t * 4)).transform("sum").to_numpy()
    tested = np.flatnonzero(clean.tested & ~clean.slip & (n_tested >= 4))
    for n_cyc in (1, -1):
        rows = rng.choice(tested, 40, replace=False)
        cp = obs["cp_cyc"].to_numpy().copy()
        for r in rows:  # a slip shifts every later epoch of the satellite
            cp[(sat == sat[r]) & (t > t[r] - 1e-3)] += n_cyc
        res = detect_slips(obs.assign(cp_cyc=cp), cfg)
        hit = (res.reasons[rows] & SlipReason.DOPPLER) != 0
        assert hit.all(), t[rows[~hit]]
        new = res.slip & ~clean.slip
        new[rows] = False
        assert not new.any()


# --- one clock, one table; the epoch velocity's variance -----------------------------------


def _white_phase_log(seed: int = 3, n: int = 240, sigma_m: float = 0.003) -> FlightLog:
    """A static receiver at synth.R_TRUE, 1 s epochs, noise-free code and white phase
    noise of ``sigma_m`` (no Doppler)."""
    from mavpost.geo.wgs84 import C_MPS
    from tests.unit.gnss import synth

    gps = synth.constellation("G")
    t = float(gps["t_toe_s"].iloc[0]) + np.arange(n, dtype=float)
    obs = synth.pseudoranges(gps, t, min_el_deg=12.0)
    lam = C_MPS / obs["freq_hz"].to_numpy()
    rng = np.random.default_rng(seed)
    obs["cp_cyc"] = (obs["pr_m"].to_numpy() + sigma_m * rng.standard_normal(len(obs))) / lam
    return FlightLog(gnss_obs=obs, ephemeris=gps, iono=synth.IONO)


def test_epoch_velocity_sigma_accounts_for_the_shared_epoch() -> None:
    """With white phase noise only, the mean of the two intervals around an epoch is
    (φ₊ − φ₋)/2Δt: the shared epoch cancels.  Its σ must say so (error/σ std ≈ 1; with
    the intervals taken as independent it would be 1/√2 ≈ 0.71)."""
    from mavpost.gnss.config import GnssModelConfig
    from mavpost.gnss.spp import SppConfig
    from mavpost.gnss.tdcp import VelocityConfig

    model = GnssModelConfig(phase_a_m=0.003, phase_b_m=0.0, phase_rate_mps=0.0)
    cfg = GnssConfig(spp=SppConfig(model=model), velocity="tdcp",
                     velocity_options=VelocityConfig(slips=None, k_sigma=10.0))
    sol = gnss_solution(_white_phase_log(), cfg)
    v = sol.table[["vn_mps", "ve_mps", "vd_mps"]].to_numpy()
    sd = sol.table[["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]].to_numpy()
    ok = np.all(np.isfinite(v), axis=1)
    assert ok.sum() > 200
    z = (v[ok] / sd[ok]).std(axis=0)
    assert np.all((z > 0.85) & (z < 1.2)), z


def test_gnss_measurements_carry_the_spp_clock_into_the_epochs_table() -> None:
    from mavpost.gnss.pipeline import gnss_measurements, with_receiver_clock

    log = _white_phase_log(n=30)
    tab = gnss_measurements(log)
    np.testing.assert_allclose(tab.rcv_clock_s, 1.0e-4, atol=1e-10)  # synth's clock
    assert tab.tdcp_rows(5).z_m.size >= 4
    ep = with_receiver_clock(log, tab).gnss_epochs
    assert ep is not None and len(ep) == 30
    np.testing.assert_allclose(ep["rcv_clock_s"], 1.0e-4, atol=1e-10)


def test_epoch_velocity_in_a_turn_uses_the_fourth_order_difference() -> None:
    """A cubic motion (constant jerk j, the turn's a·ω): the mean of the two adjacent
    intervals is off by Δt²/6 · j (12 m/s³ → 0.125 m/s at 4 Hz); the fourth-order
    difference over four intervals is exact, and its σ is that of the weights
    (−1, 7, 7, −1)/12 on independent intervals (√(100/144) σ_interval).  Epochs without
    four equal intervals around them keep the two-interval mean."""
    t = 1.4e9 + 0.25 * np.arange(16)
    tau = t - t[0]
    jerk = np.array([12.0, -6.0, 0.0])
    r = np.outer(tau, [25.0, 0.0, 1.0]) + np.outer(tau ** 3, jerk) / 6.0
    ok = np.ones(t.size - 1, dtype=bool)
    v_n, sd, _, _ = velocity_at_epochs(_interval_result(t, r, ok), t)
    v_true = np.array([25.0, 0.0, 1.0]) + 0.5 * np.outer(tau ** 2, jerk)
    inner = np.arange(2, t.size - 2)
    np.testing.assert_allclose(v_n[inner, :2], v_true[inner, :2], atol=1e-9)
    np.testing.assert_allclose(sd[inner, :2], 1e-2 * np.sqrt(100 / 144), rtol=1e-9)
    # no curvature in D: the two-interval mean and its σ
    np.testing.assert_allclose(v_n[inner, 2], 1.0, atol=1e-9)
    np.testing.assert_allclose(sd[inner, 2], 1e-2 * np.sqrt(0.5), rtol=1e-9)
    edge = np.array([1, t.size - 2])  # one interval short of four
    np.testing.assert_allclose(v_n[edge, :2] - v_true[edge, :2],
                               np.tile(0.25 ** 2 / 6 * jerk[:2], (2, 1)), atol=1e-9)


def test_variance_factor_pools_the_neighbouring_residuals_and_never_shrinks() -> None:
    from mavpost.gnss.tdcp import variance_factor

    omega = np.array([2.0, 8.0, 1.0, 30.0, 0.5])
    dof = np.array([2, 4, 1, 5, 0])
    good = np.array([True, True, True, False, True])
    f = variance_factor(omega, dof, good, 3)
    # centred windows of 3, the bad interval and dof 0 left out
    np.testing.assert_allclose(f, [10 / 6, 11 / 7, 9 / 5, 1.0, 1.0])
    np.testing.assert_array_equal(variance_factor(omega, dof, good, 0), 1.0)
