"""The gtsam smoother on a 90 s window of the sample flight (static end, take-off, climb),
with 50 m outliers injected on one satellite and a 10 s GNSS outage: attitude and
velocity against the truth, the outliers rejected, the outage bridged by the IMU.
The whole flight is measured in benchmarks/bench_smoother.py."""

from __future__ import annotations

import numpy as np
import pytest

from mavpost.formats.registry import open_log
from mavpost.fusion.smoother import SmootherConfig, run_smoother, seed_from_gnss
from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error
from mavpost.sample_data import sample_data_dir

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def smoothed():
    d = sample_data_dir()
    log = open_log([d / "flight.mcap", d / "flight.obs", d / "flight.nav"])
    t0 = float(log.imu["t_gps_s"].iloc[0])
    obs = log.gnss_obs.copy()
    t = obs["t_gps_s"].to_numpy()
    sat0 = obs.loc[(t > t0 + 100) & (t < t0 + 101), "sat"].iloc[0]
    bad = (obs["sat"] == sat0).to_numpy() & (t > t0 + 100) & (t < t0 + 102)
    obs.loc[bad, "pr_m"] += 50.0
    res = run_smoother(log.replace(gnss_obs=obs), SmootherConfig(seed="gnss"),
                       t_start_gps_s=t0 + 40.0, t_end_gps_s=t0 + 130.0,
                       outages=[(110.0, 10.0)])
    truth = np.load(d / "truth.npz")
    return res, truth, sat0, (t0 + 100, t0 + 102)


def test_attitude_velocity_and_sigma_against_the_truth(smoothed) -> None:
    res, truth, _, _ = smoothed
    tab = res.solution.table
    t = tab["t_gps_s"].to_numpy()
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    on = np.abs(tt[k] - t) < 1e-3
    C_est = C_from_euler(tab.roll_rad.to_numpy(), tab.pitch_rad.to_numpy(),
                         tab.yaw_rad.to_numpy())[on]
    dpsi = np.degrees(attitude_error(C_est, C_from_quat(truth["traj_q_nb"][k[on]])))
    rms = np.sqrt((dpsi**2).mean(axis=0))
    assert rms[0] < 0.3 and rms[1] < 0.3 and rms[2] < 1.0, rms
    dv = tab[["vn_mps", "ve_mps", "vd_mps"]].to_numpy()[on] - truth["traj_v_eb_n"][k[on]]
    assert np.sqrt((dv**2).mean()) < 0.05
    sig = np.degrees(tab[["roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad"]].to_numpy()[on])
    assert np.all(np.isfinite(sig)) and np.all(sig > 0)
    # the attitude 1σ is neither wildly optimistic nor useless: errors mostly within 3σ
    frac = np.mean(np.abs(dpsi) < 3.0 * np.maximum(sig, 1e-6), axis=0)
    assert np.all(frac > 0.8), frac
    assert np.all(sig.mean(axis=0) < 3.0)


def test_injected_outliers_are_rejected_and_recorded(smoothed) -> None:
    res, _, sat0, (a, b) = smoothed
    m = res.measurements
    hit = (m["kind"] == "pr") & (m["sat"] == sat0) & (m["t_gps_s"] > a) & (m["t_gps_s"] < b)
    assert hit.sum() >= 6
    assert set(m.loc[hit, "status"]) == {"rejected"}
    assert np.all(np.abs(m.loc[hit, "innovation"]) > 40.0)
    clean = (m["kind"] == "pr") & ~hit
    assert (m.loc[clean, "status"] == "rejected").mean() < 0.01
    assert set(m["status"]) <= {"used", "down-weighted", "rejected"}


def test_outage_epochs_stay_in_the_solution_without_measurements(smoothed) -> None:
    res, truth, _, (a, _) = smoothed
    t0 = a - 100.0
    tab = res.solution.table
    t = tab["t_gps_s"].to_numpy()
    assert np.allclose(np.diff(t), 0.25, atol=1e-3)  # no gap: the IMU carries the outage
    inside = (t >= t0 + 110.0) & (t < t0 + 120.0)
    assert inside.sum() == 40
    assert tab.loc[inside, "n_sat"].max() == 0
    m = res.measurements["t_gps_s"].to_numpy()
    assert not np.any((m >= t0 + 110.0) & (m < t0 + 120.0))
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    on = (np.abs(tt[k] - t) < 1e-3) & inside
    C_est = C_from_euler(tab.roll_rad.to_numpy(), tab.pitch_rad.to_numpy(),
                         tab.yaw_rad.to_numpy())[on]
    dpsi = np.degrees(attitude_error(C_est, C_from_quat(truth["traj_q_nb"][k[on]])))
    assert np.abs(dpsi).max() < 1.0


def test_gnss_seed_of_a_window_that_starts_in_a_steep_turn() -> None:
    """A window that starts in the 60° turns, where the GNSS velocity drops out twice per
    circle (fewer than four satellites): the GNSS-only seed carries the attitude through
    the gaps by the gyros, so it stays within degrees of the truth (a held course gave
    57° here), close enough for the smoother to converge from it."""
    d = sample_data_dir()
    log = open_log([d / "flight.mcap", d / "flight.obs", d / "flight.nav"])
    t0 = float(log.imu["t_gps_s"].iloc[0])

    def cut(df):
        t = df["t_gps_s"].to_numpy()
        return df.loc[(t >= t0 + 450.0) & (t <= t0 + 510.0)].reset_index(drop=True)

    w = log.replace(imu=cut(log.imu), gnss_obs=cut(log.gnss_obs))
    t_ep = np.unique(np.round(w.gnss_obs["t_gps_s"].to_numpy(), 6))[1:]
    seed = seed_from_gnss(w, t_ep, 0.2)
    truth = np.load(d / "truth.npz")
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t_ep - 1e-4), 0, len(tt) - 1)
    on = np.abs(tt[k] - t_ep) < 1e-3
    dpsi = np.degrees(attitude_error(seed.C_nb[on], C_from_quat(truth["traj_q_nb"][k[on]])))
    assert np.abs(dpsi).max() < 15.0, np.abs(dpsi).max(axis=0)
    assert np.sqrt((dpsi**2).mean()) < 3.0


def test_a_window_too_short_to_measure_the_multipath_takes_the_profile_figure(smoothed
                                                                               ) -> None:
    """90 s of code minus carrier cannot separate a 30 s Gauss–Markov multipath from the
    white noise (the fit leaves a negative white variance): the smoother takes the
    profile's figure instead of a nonsensical measurement, and the 50 m outliers stay
    far outside the kernel (the previous test)."""
    res, _, _, _ = smoothed
    cfg = res.solution.config
    assert cfg["code_multipath_source"] == "profile"
    assert cfg["code_multipath_sigma_m"] == 1.0
