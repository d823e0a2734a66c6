"""GNSS receiver model: masking and tracking, observation equations, clock steering,
slips and LLI, stream independence, the clock model and the noise processes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mavpost.formats.rinex import read_nav
from mavpost.geo.frames import ecef_from_lla, elevation_azimuth
from mavpost.geo.rotations import C_from_euler, quat_from_C
from mavpost.geo.wgs84 import C_MPS, gravity_n, omega_ie_n
from mavpost.gnss.ephemeris import sat_pos_vel_clk
from mavpost.sim.clock import ClockConfig, process_noise, simulate_clock
from mavpost.sim.gnss_model import (
    LAMBDA_L1_M,
    GnssConfig,
    antenna_motion,
    epoch_grid,
    simulate_gnss,
    track_mask,
    truth_ephemeris,
    visible_mask,
)
from mavpost.sim.streams import child_rng, gauss_markov, gauss_markov2
from mavpost.sim.trajectory import Trajectory

NAV = Path(__file__).resolve().parents[3] / "sample_data" / "flight.nav"
T0 = 1398778440.0  # 2024-05-03 13:34:00 GPST, inside flight.nav's validity
LAT, LON, H = np.deg2rad(52.319), np.deg2rad(10.556), 90.0

QUIET = GnssConfig(code_sigma_zenith_m=0.0, code_mp_sigma_m=0.0, phase_sigma_m=0.0,
                   phase_mp_sigma_m=0.0, doppler_sigma_mps=0.0, slip_rate_per_s=0.0,
                   cn0_sigma_dbhz=0.0, cn0_fading_sigma_db=0.0)
STEADY = ClockConfig(h0=0.0, h_minus2=0.0)
"""A clock without noise (start offset and frequency still random)."""


def static_trajectory(duration_s: float = 60.0, rate_hz: float = 10.0, roll_deg: float = 0.0,
                      yaw_deg: float = 0.0) -> Trajectory:
    """A receiver at rest at Braunschweig, at a fixed attitude."""
    n = round(duration_s * rate_hz) + 1
    t = T0 + np.arange(n) / rate_hz
    C = C_from_euler(np.deg2rad(roll_deg), 0.0, np.deg2rad(yaw_deg))
    w = C.T @ omega_ie_n(LAT)
    f = -C.T @ gravity_n(LAT, H)
    return Trajectory(t, np.full(n, LAT), np.full(n, LON), np.full(n, H), np.zeros((n, 3)),
                      np.tile(quat_from_C(C), (n, 1)), np.tile(w, (n, 1)), np.tile(f, (n, 1)),
                      np.zeros(n, dtype=np.int8))


@pytest.fixture(scope="module")
def eph():
    nav = read_nav(NAV)
    return nav.ephemeris, nav.iono["gps_alpha"], nav.iono["gps_beta"]


def run(traj, cfg, eph, clock_cfg=None, seed=3):
    e, a, b = eph
    clock_cfg = clock_cfg or ClockConfig()
    tags = epoch_grid(float(traj.t_gps_s[0]), float(traj.t_gps_s[-1]), cfg.rate_hz)
    clock = simulate_clock(tags, clock_cfg, child_rng(seed, "clock"))
    motion = antenna_motion(traj.at(tags - clock.bias_s), cfg.lever_arm_ba_b_m)
    t0, t1 = float(traj.t_gps_s[0]), float(traj.t_gps_s[-1])
    truth_eph = truth_ephemeris(e, cfg.prns, t0, t1)
    obs, epochs, truth = simulate_gnss(clock, motion, truth_eph, a, b, cfg,
                                       child_rng(seed, "gnss"))
    return obs, epochs, truth, clock


# --- masking and tracking ------------------------------------------------------------


def test_track_mask_delays_reacquisition_but_not_the_first_lock():
    vis = np.array([1, 1, 0, 1, 1, 1, 1, 1, 0, 0, 1, 1], dtype=bool)[:, None]
    got = track_mask(vis, 3)[:, 0].astype(int).tolist()
    assert got == [1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0]
    assert track_mask(np.array([0, 1, 1, 1, 1], dtype=bool)[:, None], 2)[:, 0].tolist() == [
        False, False, False, True, True]


def test_visible_mask_uses_both_elevations():
    cfg = GnssConfig()
    el = np.deg2rad([4.9, 5.0, 30.0, 30.0, np.nan])
    ea = np.deg2rad([40.0, 40.0, 9.9, 10.0, 40.0])
    assert visible_mask(el, ea, cfg).tolist() == [False, True, False, True, False]


def _azimuths_deg(eph, truth, epoch: int) -> np.ndarray:
    """(S,) azimuth of each grid satellite at one epoch, seen from the start point, °."""
    e = truth_ephemeris(eph[0], GnssConfig().prns, T0, T0 + 20.0)
    rows = truth.eph_rows
    have = rows >= 0
    az = np.full(rows.size, np.nan)
    st = sat_pos_vel_clk(e, rows[have], np.full(have.sum(), truth.epoch_t_true_s[epoch]))
    az[have] = elevation_azimuth(ecef_from_lla(LAT, LON, H), st.r_e_m)[1]
    return np.rad2deg(az)


@pytest.mark.parametrize("roll_deg", [60.0, -60.0])
def test_bank_hides_satellites_on_the_high_wings_side(eph, roll_deg):
    """The antenna on top of the fuselage (boresight −z_b) tilts with the aircraft
    towards the low wing, so the satellites it loses are those low on the *high* wing's
    side (the outside of the turn), which fall below its tilted 10° horizon."""
    level = run(static_trajectory(20.0), QUIET, eph)[2]
    banked = run(static_trajectory(20.0, roll_deg=roll_deg), QUIET, eph)[2]
    assert banked.visible.sum(axis=1).max() < level.visible.sum(axis=1).min()
    lost = level.visible[0] & ~banked.visible[0]
    assert lost.any()
    # heading north: right wing down (+roll) hides the west, left wing down the east
    az = _azimuths_deg(eph, level, 0)
    high_side = (az > 180.0) if roll_deg > 0 else (az < 180.0)
    assert np.all(high_side[lost]), (az[lost], roll_deg)
    # and none on the low wing's side is lost: there the antenna looks further down
    assert np.all(banked.visible[0][level.visible[0] & ~high_side])


# --- observation equations ------------------------------------------------------------


def test_noise_free_observations_follow_the_observation_equations(eph):
    obs, epochs, truth, clock = run(static_trajectory(30.0), QUIET, eph)
    e = truth.obs_epoch
    common = truth.obs_range_m + C_MPS * (clock.bias_s[e] - truth.obs_sat_clk_s) \
        + truth.obs_tropo_m
    np.testing.assert_allclose(obs["pr_m"], common + truth.obs_iono_m, atol=1e-6)
    np.testing.assert_allclose(obs["cp_cyc"] * LAMBDA_L1_M,
                               common - truth.obs_iono_m
                               + (truth.obs_amb_cyc + truth.obs_windup_cyc) * LAMBDA_L1_M,
                               atol=1e-6)
    assert np.all(truth.obs_amb_cyc == np.round(truth.obs_amb_cyc))
    # the ionosphere is 1.3 × Klobuchar ± the slow random part
    assert np.all(truth.obs_iono_m > 0)
    # tags on the 4 Hz grid, true times = tag − bias
    np.testing.assert_allclose(np.round(epochs["t_gps_s"] * 4) / 4, epochs["t_gps_s"], atol=1e-9)
    np.testing.assert_allclose(truth.epoch_t_true_s, clock.t_tag_s - clock.bias_s, atol=1e-12)


def test_range_rate_is_the_derivative_of_the_range(eph):
    _, _, truth, _ = run(static_trajectory(40.0), QUIET, eph, STEADY)
    for c in np.unique(truth.obs_col)[:5]:
        m = truth.obs_col == c
        t = truth.epoch_t_true_s[truth.obs_epoch[m]]
        r = truth.obs_range_m[m]
        k = 8  # ±2 s central difference
        num = (r[2 * k:] - r[:-2 * k]) / (t[2 * k:] - t[:-2 * k])
        np.testing.assert_allclose(truth.obs_range_rate_mps[m][k:-k], num, atol=1e-3)


def test_doppler_is_minus_the_phase_rate(eph):
    obs, _, _, _ = run(static_trajectory(40.0), QUIET, eph, STEADY)
    for s in obs["sat"].unique()[:4]:
        o = obs[obs["sat"] == s]
        cp, t, dop = (o[c].to_numpy() for c in ("cp_cyc", "t_gps_s", "dop_hz"))
        k = 8
        rate = (cp[2 * k:] - cp[:-2 * k]) / (t[2 * k:] - t[:-2 * k])
        np.testing.assert_allclose(dop[k:-k], -rate, atol=5e-3)  # 1 mm/s


def _doppler_minus_phase_rate(obs, truth):
    """Per observation with a previous epoch in the same lock: −λ D − Δ(Φ λ) / Δt, the
    true geometric part ρ̇ − Δρ / Δt removed."""
    sat, t = obs["sat"].to_numpy(), obs["t_gps_s"].to_numpy()
    out = []
    for s in np.unique(sat):
        m = np.flatnonzero(sat == s)
        dt = np.diff(t[m])
        ok = np.isclose(dt, 0.25, rtol=0, atol=1e-6) & (np.diff(truth.obs_amb_cyc[m]) == 0)
        rr = -LAMBDA_L1_M * obs["dop_hz"].to_numpy()[m][1:]
        dphi = np.diff(obs["cp_cyc"].to_numpy()[m]) * LAMBDA_L1_M / dt
        geo = truth.obs_range_rate_mps[m][1:] - np.diff(truth.obs_range_m[m]) / dt
        out.append((rr - dphi - geo)[ok])
    return np.concatenate(out)


def test_doppler_sees_the_clock_frequency_the_phase_sees(eph):
    """The Doppler comes from the carrier NCO that makes the phase: its receiver-clock
    term is the clock's mean frequency over the epoch interval, white-frequency noise
    (h0) included, so Doppler and phase rate agree in it.  With a noise-free receiver
    and the spec's clock (whose white FM alone moves c·Δδt_r/Δt by c·√(h0/2/Δt) =
    0.19 m/s rms between 0.25 s epochs), −λD − Δ(Φλ)/Δt is its geometric part alone
    (to < 2 mm/s: satellite clock and atmosphere rates)."""
    obs, _, truth, clock = run(static_trajectory(60.0, rate_hz=4.0), QUIET, eph)
    dt = 0.25
    white_fm = C_MPS * np.sqrt(ClockConfig().h0 / 2.0 / dt)
    assert white_fm == pytest.approx(0.19, abs=0.005)
    # the clock's interval frequency does wander by that much (√2 × 0.19 between epochs)
    f = clock.interval_frequency_sps()
    assert C_MPS * np.std(np.diff(f[1:])) > 0.2
    r = _doppler_minus_phase_rate(obs, truth)
    assert r.size > 1000
    assert np.sqrt(np.mean(r**2)) < 2e-3                  # m/s (was 0.19)
    # and the Doppler carries that interval frequency (besides the satellite clock's
    # rate and the atmosphere's, millimetres per second here)
    rr = -LAMBDA_L1_M * obs["dop_hz"].to_numpy() - truth.obs_range_rate_mps
    np.testing.assert_allclose(rr, C_MPS * f[truth.obs_epoch], rtol=0, atol=0.01)


def test_cn0_falls_with_antenna_elevation(eph):
    obs, _, truth, _ = run(static_trajectory(10.0), QUIET, eph)
    el_a = truth.el_antenna_rad[truth.obs_epoch, truth.obs_col]
    cn0 = obs["cn0_dbhz"].to_numpy()
    np.testing.assert_allclose(cn0, 47.0 - 12.0 * (1 - np.sin(el_a)), atol=1e-9)
    assert np.all(obs["ssi"].to_numpy() == np.clip(np.floor(cn0 / 6), 1, 9))


def test_code_noise_grows_as_one_over_sine_elevation(eph):
    cfg = dataclasses.replace(QUIET, code_sigma_zenith_m=1.0)
    obs, _, _, _ = run(static_trajectory(300.0, rate_hz=4.0), cfg, eph)
    quiet = run(static_trajectory(300.0, rate_hz=4.0), QUIET, eph)[0]
    _, _, truth, _ = run(static_trajectory(300.0, rate_hz=4.0), QUIET, eph)
    el = truth.elev_rad[truth.obs_epoch, truth.obs_col]
    z = (obs["pr_m"].to_numpy() - quiet["pr_m"].to_numpy()) * np.sin(el)
    assert abs(z.std() - 1.0) < 0.05
    assert abs(z.mean()) < 0.05


# --- clock steering --------------------------------------------------------------------


def test_clock_jump_moves_code_and_phase_by_one_millisecond(eph):
    clk = ClockConfig(bias_init_s=0.999e-3, freq_offset_init=1e-7, h0=0.0, h_minus2=0.0)
    obs, _, truth, clock = run(static_trajectory(30.0), QUIET, eph, clock_cfg=clk)
    assert clock.jump_index.size == 1
    k = int(clock.jump_index[0])
    assert 35 <= k <= 45                       # 1 µs at 1e-7 s/s: 10 s = 40 epochs
    assert np.all(np.abs(clock.bias_s) <= 1e-3)
    np.testing.assert_allclose(clock.steer_s[k:], -1e-3)
    tk, tk1 = clock.t_tag_s[k - 1], clock.t_tag_s[k]
    assert tk1 - tk == pytest.approx(0.25, abs=1e-9)  # tags do not jump
    a = obs[np.isclose(obs["t_gps_s"], tk, rtol=0, atol=1e-6)].set_index("sat")
    b = obs[np.isclose(obs["t_gps_s"], tk1, rtol=0, atol=1e-6)].set_index("sat")
    both = a.index.intersection(b.index)
    assert len(both) >= 5
    dP = b.loc[both, "pr_m"] - a.loc[both, "pr_m"]
    dL = (b.loc[both, "cp_cyc"] - a.loc[both, "cp_cyc"]) * LAMBDA_L1_M
    dD = b.loc[both, "dop_hz"] - a.loc[both, "dop_hz"]
    # −c·1 ms common to all, plus a sub-kilometre geometric change in 0.25 s
    np.testing.assert_allclose(dP, -C_MPS * 1e-3, atol=1500.0)
    np.testing.assert_allclose(dL - dP, 0.0, atol=0.05)   # phase jumps with the code
    assert np.all(np.abs(dD) < 1.0)                        # Doppler does not
    # the jump is an integer number of cycles: 1575420
    assert pytest.approx(1575420.0, abs=1e-6) == C_MPS * 1e-3 / LAMBDA_L1_M
    assert len(np.unique(truth.obs_amb_cyc[truth.obs_col == truth.obs_col[0]])) == 1


def test_clock_process_noise_statistics():
    cfg = ClockConfig(h0=2e-19, h_minus2=2e-20, steer_threshold_s=1.0)
    dt = 0.25
    Q = process_noise(dt, cfg.h0, cfg.h_minus2)
    n = 200000
    c = simulate_clock(np.arange(n) * dt, cfg, child_rng(5, "clock"))
    dd = np.diff(c.drift_sps)
    db = np.diff(c.free_bias_s) - dt * c.drift_sps[:-1]
    assert np.var(dd) == pytest.approx(Q[1, 1], rel=0.02)
    assert np.var(db) == pytest.approx(Q[0, 0], rel=0.02)
    assert np.mean(db * dd) == pytest.approx(Q[0, 1], rel=0.1)
    assert abs(c.free_bias_s[0]) <= 1e-3 and abs(c.drift_sps[0]) <= 1e-7


@pytest.mark.parametrize(("tau_s", "rel"), [(0.25, 0.02), (1.0, 0.02), (10.0, 0.04),
                                          (100.0, 0.15)])
def test_clock_allan_variance_is_that_of_h0_and_h_minus2(tau_s, rel):
    """Independent of the discretisation: the overlapping Allan variance of the free
    oscillator's phase is σ_y²(τ) = h0/(2τ) + (2π²/3) h₋₂ τ for the one-sided S_y(f) =
    h0 + h₋₂ f⁻², so both S_f = h0/2 and S_g = 2π² h₋₂ are checked where each dominates
    (white FM at 0.25 s: 92 %; random-walk FM at 100 s: > 99 %)."""
    cfg = ClockConfig(steer_threshold_s=1.0, bias_init_s=0.0, freq_offset_init=0.0)
    dt = 0.25
    x = simulate_clock(np.arange(400000) * dt, cfg, child_rng(7, "clock")).free_bias_s
    m = round(tau_s / dt)
    avar = np.mean((x[2 * m:] - 2.0 * x[m:-m] + x[:-2 * m]) ** 2) / (2.0 * tau_s**2)
    expected = cfg.h0 / (2.0 * tau_s) + 2.0 * np.pi**2 / 3.0 * cfg.h_minus2 * tau_s
    assert avar == pytest.approx(expected, rel=rel)


def test_clock_start_is_uniform_within_the_spec():
    b = [simulate_clock(np.arange(2) * 0.25, ClockConfig(), child_rng(s, "clock")).bias_s[0]
         for s in range(400)]
    assert max(np.abs(b)) <= 1e-3
    assert np.std(b) == pytest.approx(1e-3 / np.sqrt(3), rel=0.15)


# --- slips, LLI, ambiguities ----------------------------------------------------------------


def test_slips_change_the_ambiguity_by_integers_and_lli_flags_80_percent(eph):
    cfg = dataclasses.replace(QUIET, slip_rate_per_s=0.1)
    obs, _, truth, _ = run(static_trajectory(300.0, rate_hz=4.0), cfg, eph)
    slips = truth.slips
    poisson = slips[slips["kind"] == "poisson"]
    n_sat_epochs = len(obs) - obs["sat"].nunique()
    expected = n_sat_epochs * (1 - np.exp(-0.1 * 0.25))   # P(≥ 1 event in an epoch)
    assert abs(len(poisson) - expected) < 4 * np.sqrt(expected)
    frac = poisson["lli"].mean()
    assert abs(frac - 0.8) < 4 * np.sqrt(0.16 / len(poisson))
    # the phase minus the noise-free range terms jumps by exactly the slip cycles
    for _, s in poisson.head(20).iterrows():
        m = (obs["sat"] == s["sat"]).to_numpy()
        t = obs["t_gps_s"].to_numpy()[m]
        amb = truth.obs_amb_cyc[m]
        k = int(np.flatnonzero(np.isclose(t, s["t_gps_s"], rtol=0, atol=1e-6))[0])
        assert amb[k] - amb[k - 1] == s["cycles"] != 0
        lli = obs["lli"].to_numpy()[m][k]
        assert bool(lli & 1) == bool(s["lli"])
    # the LLI bit is set nowhere else
    flagged = obs[(obs["lli"] & 1) == 1]
    assert len(flagged) == int(slips["lli"].sum())


def test_reacquisition_starts_a_new_lock(eph):
    cfg = dataclasses.replace(QUIET, elev_mask_local_deg=5.0)
    # roll from level to 60° and back: satellites drop and come back
    base = static_trajectory(60.0, rate_hz=10.0)
    n = len(base)
    roll = np.where((np.arange(n) > 150) & (np.arange(n) < 300), np.deg2rad(60.0), 0.0)
    C = C_from_euler(roll, np.zeros(n), np.zeros(n))
    traj = dataclasses.replace(base, q_nb=quat_from_C(C),
                               omega_ib_b=np.einsum("nji,j->ni", C, omega_ie_n(LAT)))
    obs, _, truth, _ = run(traj, cfg, eph)
    re = truth.slips[truth.slips["kind"] == "reacquisition"]
    gaps = []
    for _, s in re.iterrows():
        m = (obs["sat"] == s["sat"]).to_numpy()
        t = obs["t_gps_s"].to_numpy()[m]
        amb = truth.obs_amb_cyc[m]
        k = int(np.flatnonzero(np.isclose(t, s["t_gps_s"], rtol=0, atol=1e-6))[0])
        assert k > 0  # a satellite's first lock after the start is an acquisition
        # the gap before it is at least the re-acquisition delay (1 s), and the
        # satellite was tracked before: a new lock, with a new ambiguity draw
        gaps.append(t[k] - t[k - 1])
        assert cfg.reacq_delay_s == 1.0
        assert t[k] - t[k - 1] >= cfg.reacq_delay_s + 0.25 - 1e-6
        assert amb[k] != amb[k - 1]
    assert len(gaps) >= 2


def test_first_lock_after_the_start_is_an_acquisition_not_a_slip(eph):
    """Satellites hidden by a 60° bank at the log start and first tracked when the
    wings level (after the 1 s delay) start a new lock: kind "acquisition", no LLI."""
    base = static_trajectory(40.0, rate_hz=10.0)
    n = len(base)
    roll = np.where(np.arange(n) < 100, np.deg2rad(60.0), 0.0)
    C = C_from_euler(roll, np.zeros(n), np.zeros(n))
    traj = dataclasses.replace(base, q_nb=quat_from_C(C),
                               omega_ib_b=np.einsum("nji,j->ni", C, omega_ie_n(LAT)))
    obs, _, truth, _ = run(traj, QUIET, eph)
    acq = truth.slips[truth.slips["kind"] == "acquisition"]
    assert len(acq) >= 1
    assert (truth.slips["kind"] != "reacquisition").all()   # none was lost and found
    first_t = obs.groupby("sat")["t_gps_s"].min()
    t0 = float(obs["t_gps_s"].min())
    late = first_t[first_t > t0 + 1e-6]
    assert sorted(acq["sat"]) == sorted(late.index)
    np.testing.assert_allclose(acq.set_index("sat").loc[late.index, "t_gps_s"], late)
    assert (late >= T0 + 10.0 + QUIET.reacq_delay_s - 1e-6).all()  # after bank and delay
    assert (acq["cycles"] == 0).all() and not acq["lli"].any()
    first_rows = obs.reset_index(drop=True).groupby("sat").head(1)
    assert (first_rows["lli"] == 0).all()


# --- random streams ----------------------------------------------------------------------------


def test_changing_one_noise_figure_leaves_the_others_alone(eph):
    traj = static_trajectory(60.0, rate_hz=4.0)
    a = run(traj, GnssConfig(), eph)[0]
    b = run(traj, dataclasses.replace(GnssConfig(), code_sigma_zenith_m=3.0), eph)[0]
    np.testing.assert_array_equal(a["cp_cyc"], b["cp_cyc"])
    np.testing.assert_array_equal(a["dop_hz"], b["dop_hz"])
    assert not np.array_equal(a["pr_m"], b["pr_m"])


def test_gauss_markov_processes_have_their_sigma_and_correlation():
    x = gauss_markov(child_rng(2, "gm"), 400000, 0.25, 1.5, 30.0)
    assert x.std() == pytest.approx(1.5, rel=0.03)
    lag = 120  # 30 s
    assert np.corrcoef(x[:-lag], x[lag:])[0, 1] == pytest.approx(np.exp(-1.0), abs=0.03)
    y = gauss_markov2(child_rng(2, "gm2"), 400000, 1.0, 2.0, 100.0)
    assert y.std() == pytest.approx(2.0, rel=0.1)
    assert np.diff(y).std() == pytest.approx(2.0 / 100.0, rel=0.05)  # σ/τ per second
