"""The gtsam smoother through what the filter survives, on the robustness variant flight
(``sample_data/variant_clock_jump_slips.toml``: a 1 ms receiver clock jump, in-lock cycle
slips without the loss-of-lock flag, the 60° turns with fewer than four satellites at
times), with a 30 s GNSS outage and 50 m pseudorange outliers added: every epoch solved,
no wrong solution (errors within the smoother's own 1σ bounds and the sensors' physics)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavpost.formats.registry import open_log
from mavpost.fusion.config import load_config
from mavpost.fusion.filter import run_filter
from mavpost.fusion.smoother import SmootherConfig, run_smoother
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error

pytestmark = pytest.mark.slow

T_FROM, T_TO = 100.0, 290.0          # s from the log start: slips at 120 and 232 s, the jump
OUTAGE = (150.0, 30.0)               # 30 s without GNSS in the 30° turns
OUTLIER = (260.0, 262.0)             # 50 m on one satellite's pseudoranges


@pytest.fixture(scope="module")
def run(variant_flight: Path):
    log = open_log([variant_flight / "flight.mcap", variant_flight / "flight.obs",
                    variant_flight / "flight.nav"])
    t0 = float(min(log.imu["t_gps_s"].iloc[0], log.gnss_obs["t_gps_s"].iloc[0]))
    obs = log.gnss_obs.copy()
    t = obs["t_gps_s"].to_numpy()
    win = (t > t0 + OUTLIER[0]) & (t < t0 + OUTLIER[1])
    sat0 = obs.loc[win, "sat"].iloc[0]
    bad = win & (obs["sat"] == sat0).to_numpy()
    obs.loc[bad, "pr_m"] += 50.0
    bad_log = log.replace(gnss_obs=obs)
    # seeded by the forward filter over the whole flight (it aligns on the ground), with
    # the same outage; the smoother then works on the window
    fres = run_filter(bad_log, load_config("tdcp20", log.meta.sensor_specs), outages=[OUTAGE])
    res = run_smoother(bad_log, SmootherConfig(), filter_result=fres,
                       t_start_gps_s=t0 + T_FROM, t_end_gps_s=t0 + T_TO, outages=[OUTAGE])
    truth = dict(np.load(variant_flight / "truth.npz"))
    info = json.loads((variant_flight / "truth.json").read_text())
    return res, truth, info, t0, sat0


def _errors(res, truth):
    tab = res.solution.table
    t = tab["t_gps_s"].to_numpy()
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, tt.size - 1)
    ok = np.abs(tt[k] - t) < 1e-3
    s, k = tab.loc[ok], k[ok]
    C = C_from_euler(s.roll_rad.to_numpy(), s.pitch_rad.to_numpy(), s.yaw_rad.to_numpy())
    att = np.degrees(attitude_error(C, C_from_quat(truth["traj_q_nb"][k])))
    lat, lon = truth["traj_lat_rad"][k], truth["traj_lon_rad"][k]
    d_e = (np.asarray(ecef_from_lla(s.lat_rad.to_numpy(), s.lon_rad.to_numpy(),
                                    s.h_m.to_numpy())).reshape(-1, 3)
           - np.asarray(ecef_from_lla(lat, lon, truth["traj_h_m"][k])).reshape(-1, 3))
    pos = np.einsum("nij,nj->ni", C_ne(lat, lon), d_e)
    vel = s[["vn_mps", "ve_mps", "vd_mps"]].to_numpy() - truth["traj_v_eb_n"][k]
    sig = s[["pn_sigma_m", "pe_sigma_m", "pd_sigma_m"]].to_numpy()
    return t[ok], att, pos, vel, sig


def test_every_epoch_is_solved_through_the_events(run) -> None:
    res, _, info, t0, _ = run
    t = res.solution.table["t_gps_s"].to_numpy()
    assert np.allclose(np.diff(t), 0.25, atol=1e-3)           # no gap, outage included
    inside = (t >= t0 + OUTAGE[0]) & (t < t0 + OUTAGE[0] + OUTAGE[1])
    assert inside.sum() >= 4 * OUTAGE[1] - 2
    jumps = [j for j in info["clock"]["jumps_gps_s"] if t0 + T_FROM < j < t0 + T_TO]
    assert jumps, "the variant's clock jump is inside the window"
    assert res.solution.config["clock_jumps"] >= len(jumps)
    n_sat = res.solution.table["n_sat"].to_numpy()
    assert np.any((n_sat > 0) & (n_sat < 4)), "the window holds epochs with < 4 satellites"


def test_no_wrong_solution(run) -> None:
    res, truth, _, t0, _ = run
    t, att, pos, vel, sig = _errors(res, truth)
    tab = res.solution.table.set_index("t_gps_s")
    vsig = tab.loc[t, ["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]].to_numpy()
    out = (t >= t0 + OUTAGE[0]) & (t < t0 + OUTAGE[0] + OUTAGE[1])
    # attitude: the IMU bridges the outage, TDCP the rest
    assert np.max(np.abs(att[:, :2])) < 1.0 and np.max(np.abs(att[:, 2])) < 3.0, \
        np.abs(att).max(axis=0)
    # velocity: inside its own 1σ bounds everywhere (the outage's 1σ grows with the
    # accelerometer errors), at the TDCP's centimetre level outside the outage
    assert np.all(np.abs(vel) < 5.0 * vsig + 0.01), np.max(np.abs(vel) / vsig, axis=0)
    rms = np.sqrt((vel[~out] ** 2).mean(axis=0))
    assert np.all(rms < 0.03), rms
    # position: inside 4σ of the smoother's own 1σ on every epoch (the 1σ holds the
    # broadcast orbit and atmosphere errors), and within the stand-alone GNSS class
    assert np.all(np.abs(pos) < 4.0 * sig + 0.5), np.max(np.abs(pos) / sig, axis=0)
    assert np.max(np.linalg.norm(pos, axis=1)) < 15.0


def test_outliers_and_slips_do_not_drag_the_solution(run) -> None:
    res, truth, _, t0, sat0 = run
    m = res.measurements
    mt = m["t_gps_s"].to_numpy()
    bad = (m["kind"] == "pr").to_numpy() & (m["sat"] == sat0).to_numpy() \
        & (mt > t0 + OUTLIER[0]) & (mt < t0 + OUTLIER[1])
    assert bad.sum() >= 6
    assert set(m.loc[bad, "status"]) == {"rejected"}
    # the forced in-lock slips (no LLI): their TDCP is not used at full weight
    kind = truth["gnss_slip_kind"].astype(str)
    forced = kind == "forced"
    for ts, sat in zip(truth["gnss_slip_t_gps_s"][forced], truth["gnss_slip_sat"][forced],
                       strict=True):
        if not (t0 + T_FROM < ts < t0 + T_TO):
            continue
        name = sat if isinstance(sat, str) else f"G{int(sat):02d}"
        # the interval (t − 0.25 s, t] that holds the slip (none: the layer cut the pair)
        near = (m["kind"] == "tdcp").to_numpy() & (m["sat"] == name).to_numpy() \
            & (mt >= ts - 1e-3) & (mt - 0.25 < ts - 1e-3)
        assert not (m.loc[near, "status"] == "used").any(), (ts, name)
