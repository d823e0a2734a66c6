"""The layer's wind-up against the simulator's (written independently), with a bound
derived from the one input in which they differ: their low-precision Sun models.

Given the same satellite positions, receiver position and attitude, the two compute the
same Wu et al. (1993) angle; only the satellite's nominal yaw-steering axes differ,
because y_s = ẑ_s × ŝ / |ẑ_s × ŝ| takes each one's Sun direction ŝ.  A Sun direction
off by δ turns y_s (and x_s) about ẑ_s by at most δ / |ẑ_s × ŝ| — large only near
orbit noon and midnight — and a rotation of the satellite's dipole about ẑ_s changes
the wind-up by at most that angle / cos η (η ≤ 13.9°: the largest nadir angle of a
GPS satellite seen from the Earth).  So per row

    |w_layer − w_sim| ≤ δ / (|ẑ_s × ŝ| cos η_max) / 2π.

The layer's Sun turned the Earth with Terrestrial instead of Universal Time (0.29°)
and missed the precession to the equinox of date (0.36°); both are fixed.  With the old
Sun the two implementations differed by up to 4.4e-3 cycles on these tracks, but the
change of that difference along a track stayed below 1.1e-3 cycles: the Sun models do
not explain the 6.6e-3 cycles of the earlier cross-check on changes along the sample
flight's tracks (its inputs came from the truth file, not the simulator's own arrays);
this test compares the two with identical inputs.

Rebuilt from the current truth file's own inputs (trajectory at the true reception
times, antenna with its lever arm, the truth satellite positions), the layer matches the
wind-up the simulator recorded on the three gap-free tracks G08, G10, G27 to ≤ 4.1e-4
cycles (≤ 3.1e-3 with the pre-fix Sun code).  The 6.6e-3 of the first cross-check does
not reproduce: that truth file (attitude sampled at 100 Hz) has since been regenerated
(trajectory now stored at 10 Hz).  The last test keeps the two together.
"""

from __future__ import annotations

import numpy as np

from mavpost.geo.frames import C_en, ecef_from_lla
from mavpost.geo.rotations import C_from_rotvec
from mavpost.gnss.windup import (
    C_BA_UP,
    sun_position_e,
    windup_change_cycles,
    windup_cycles,
    windup_track,
)
from mavpost.sample_data import sample_data_dir
from mavpost.sim.windup import phase_windup_cyc, sun_direction_e

ETA_MAX = np.arcsin(6378137.0 / 26560e3)


def _tracks(n_sats: int = 6) -> list[tuple[np.ndarray, np.ndarray]]:
    """(t, r_s) of the sample flight's longest satellite tracks (true geometry)."""
    with np.load(sample_data_dir() / "truth.npz") as z:
        t, sat, rs = z["gnss_obs_t_gps_s"], z["gnss_obs_sat"], z["gnss_obs_sat_r_e_m"]
    ids, counts = np.unique(sat, return_counts=True)
    out = []
    for s in ids[np.argsort(-counts)][:n_sats]:
        m = sat == s
        o = np.argsort(t[m])
        out.append((t[m][o], rs[m][o]))
    return out


def _turning(t: np.ndarray) -> np.ndarray:
    """(E, 3, 3) C_nb of a 60° banked turn, a full circle every 9 s."""
    yaw = 2 * np.pi * (t - t[0]) / 9.0
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.zeros((t.size, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    return rz @ C_from_rotvec(np.array([np.deg2rad(60.0), 0.0, 0.0]))


def _sun_bound(t: np.ndarray, rs: np.ndarray) -> np.ndarray:
    """Per row: the largest wind-up difference the two Sun models can cause, cycles."""
    s_lay = sun_position_e(t)
    s_lay /= np.linalg.norm(s_lay, axis=1, keepdims=True)
    s_sim = sun_direction_e(t)
    delta = np.arccos(np.clip(np.sum(s_lay * s_sim, axis=1), -1.0, 1.0))
    z_s = -rs / np.linalg.norm(rs, axis=1, keepdims=True)
    g = np.linalg.norm(np.cross(z_s, s_sim), axis=1)
    return np.asarray(delta / (g * np.cos(ETA_MAX)) / (2 * np.pi))


def test_layer_and_simulator_agree_within_the_sun_model_bound() -> None:
    lat, lon = np.deg2rad(47.4), np.deg2rad(8.5)
    r_a = np.asarray(ecef_from_lla(lat, lon, 500.0), dtype=np.float64).reshape(3)
    c_en = np.asarray(C_en(lat, lon)).reshape(3, 3)
    worst = 0.0
    for t, rs in _tracks():
        c_nb = _turning(t)
        n = t.size
        w_sim = phase_windup_cyc(rs[:, None, :], np.tile(r_a, (n, 1)), t, c_nb,
                                 np.full(n, lat), np.full(n, lon))[:, 0]
        w_lay = windup_track(r_a, np.einsum("ij,ejk,kl->eil", c_en, c_nb, C_BA_UP), rs, t)
        d = w_lay - w_sim
        d -= np.round(d)
        bound = _sun_bound(t, rs) + 1e-9
        assert np.all(np.abs(d) <= bound), (np.abs(d) / bound).max()
        assert abs(w_lay[-1] - w_lay[0]) > 10.0  # the turn really winds the phase up
        worst = max(worst, float(np.abs(d).max()))
    assert worst < 1e-3  # both Sun models good to ~0.1°: well below a millimetre


def test_interval_change_needs_no_state_and_restarts_after_a_gap() -> None:
    lat, lon = np.deg2rad(47.4), np.deg2rad(8.5)
    r_a = np.asarray(ecef_from_lla(lat, lon, 500.0), dtype=np.float64).reshape(3)
    c_en = np.asarray(C_en(lat, lon)).reshape(3, 3)
    t, rs = _tracks(1)[0]
    c_ea = np.einsum("ij,ejk,kl->eil", c_en, _turning(t), C_BA_UP)
    w = windup_track(r_a, c_ea, rs, t)
    dw = windup_change_cycles(r_a, c_ea[:-1], rs[:-1], t[:-1], r_a, c_ea[1:], rs[1:], t[1:])
    np.testing.assert_allclose(dw, np.diff(w), atol=1e-9)
    # A gap of 20 s: the antenna turned 2.2 times; the whole turns are not observable, so
    # the track restarts (previous NaN) in (−½, ½] and its changes are right again.
    k = int(np.searchsorted(t, t[0] + 20.0))
    w_new = windup_cycles(r_a, c_ea[k:], rs[k:], t[k:], previous_cyc=np.full(t.size - k,
                                                                             np.nan))
    assert np.all((w_new > -0.5) & (w_new <= 0.5))
    restarted = windup_track(r_a, c_ea[k:], rs[k:], t[k:])
    np.testing.assert_allclose(np.diff(restarted), np.diff(w[k:]), atol=1e-9)
    assert abs((w[k] - w[0]) - (restarted[0] - w[0])) > 1.0  # whole turns were lost


def test_layer_rebuilds_the_sample_flights_recorded_windup() -> None:
    """The wind-up the simulator wrote into the truth file, rebuilt by the layer from the
    truth file's own trajectory (at the true reception times, antenna with its lever
    arm) and satellite positions: every change along a track (split at tracking gaps)
    agrees within the two Sun models' bound (≈ 3e-4 cycles, 0.05 mm, on this flight)."""
    from mavpost.geo.frames import lla_from_ecef
    from mavpost.sim.config import SimConfig
    from mavpost.sim.trajectory import Trajectory

    with np.load(sample_data_dir() / "truth.npz") as z:
        traj = Trajectory(*(z[f"traj_{k}"] for k in (
            "t_gps_s", "lat_rad", "lon_rad", "h_m", "v_eb_n", "q_nb", "omega_ib_b",
            "f_ib_b", "phase")))
        tags, t_true = z["clock_t_tag_s"], z["clock_t_true_s"]
        t, sat = z["gnss_obs_t_gps_s"], z["gnss_obs_sat"]
        rs, w_sim = z["gnss_obs_sat_r_e_m"], z["gnss_obs_windup_cyc"]
    tq = t_true[np.searchsorted(tags, t - 1e-6)]
    st = traj.at(tq)
    r_a, _ = st.lever_arm_ecef(SimConfig().gnss.lever_arm_ba_b_m)
    lat, lon, _ = (np.atleast_1d(a) for a in lla_from_ecef(r_a))
    c_ea = np.einsum("eij,ejk,kl->eil", np.asarray(C_en(lat, lon)).reshape(-1, 3, 3),
                     st.C_nb, C_BA_UP)
    bound = _sun_bound(tq, rs)
    n_checked = 0
    for s in np.unique(sat):
        m = np.flatnonzero(sat == s)
        m = m[np.argsort(t[m])]
        for seg in np.split(m, np.flatnonzero(np.diff(t[m]) > 0.3) + 1):
            if seg.size < 2:
                continue
            d = np.diff(windup_track(r_a[seg], c_ea[seg], rs[seg], tq[seg]) - w_sim[seg])
            assert np.all(np.abs(d) <= bound[seg][1:] + bound[seg][:-1] + 1e-9)
            n_checked += d.size
    assert n_checked > 15000
