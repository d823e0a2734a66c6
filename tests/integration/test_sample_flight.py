"""The bundled sample flight: regenerated once, it matches sample_data/, and it is realistic.

Realism is checked on the regenerated files against the truth file, with methods
independent of the simulator: a weighted least-squares SPP on the RINEX files,
carrier-minus-code and time-differenced carrier phase against the true ionosphere and
range, the slips and LLI flags, the clock steering, the satellites tracked against the
bank angle, the moving obstacle's track and the laser geometry.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.mcap import read_mcap
from mavpost.formats.registry import open_log
from mavpost.formats.rinex import read_nav, read_obs
from mavpost.geo.frames import ecef_from_lla, elevation_azimuth, lla_from_ecef, ned_from_ecef
from mavpost.geo.rotations import C_from_quat
from mavpost.geo.time import datetime_from_gps
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.atmosphere import klobuchar_delay, saastamoinen_delay
from mavpost.gnss.ephemeris import F_L1_HZ, geometric_range, group_delay_s, transmit_states
from mavpost.gnss.spp import spp_log
from mavpost.log import FlightLog
from mavpost.sim.config import SimConfig
from mavpost.sim.start_time import search_start_times
from mavpost.sim.trajectory import Trajectory
from mavpost.sim.world import C_wn
from tests.flights import assert_same_flight

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
LAMBDA = C_MPS / F_L1_HZ
FILES = ("flight.mcap", "flight.obs", "flight.nav", "reference.csv", "truth.npz",
         "truth.json", "config.toml")


@pytest.fixture(scope="module")
def flight(sample_flight: Path) -> Path:
    """The sample flight, simulated afresh (default configuration, seed 1)."""
    return sample_flight


@pytest.fixture(scope="module")
def mcap_log(flight: Path) -> FlightLog:
    """flight.mcap as mavpost's MCAP reader reads it (read once for the module)."""
    return read_mcap(flight / "flight.mcap")[0]


@pytest.fixture(scope="module")
def truth(flight: Path) -> dict[str, np.ndarray]:
    with np.load(flight / "truth.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def tj(flight: Path) -> dict:
    return json.loads((flight / "truth.json").read_text())


@pytest.fixture(scope="module")
def obs(flight: Path) -> pd.DataFrame:
    o = read_obs(flight / "flight.obs").gnss_obs
    assert o is not None
    return o


@pytest.fixture(scope="module")
def traj(truth: dict[str, np.ndarray]) -> Trajectory:
    """The (decimated) truth trajectory from truth.npz, interpolable with .at()."""
    return Trajectory(*(truth[f"traj_{k}"] for k in (
        "t_gps_s", "lat_rad", "lon_rad", "h_m", "v_eb_n", "q_nb", "omega_ib_b", "f_ib_b",
        "phase")))


def _phase_at(traj: Trajectory, tj: dict, t: np.ndarray) -> np.ndarray:
    names = tj["phase_names"]
    return np.asarray(names)[traj.at(t).phase]


# --- the files match sample_data/ ------------------------------------------------------------


def test_regenerated_flight_matches_sample_data(flight: Path):
    """The same flight as the bundled one, to the guarantee of sample_data/README.md:
    byte-identical on this machine's software stack, and on any x86-64 CPU
    flight.nav and config.toml byte-identical and everything else within the stated
    tolerances (tests/flights.py: assert_same_flight)."""
    for name in FILES:
        assert (SAMPLE / name).is_file(), f"sample_data/{name} is missing"
        assert (flight / name).stat().st_size > 0
    assert_same_flight(flight, SAMPLE)
    ja = json.loads((flight / "truth.json").read_text())
    assert ja["seed"] == 1 and ja["config"] == json.loads(
        (SAMPLE / "truth.json").read_text())["config"]


def test_start_time_meets_the_search_rule(tj: dict):
    """The geometry drops below four satellites in the 60° turns, while four stay
    tracked at every airborne moment outside them (sample_data/README.md)."""
    cfg = SimConfig()
    eph = read_nav(SAMPLE / "flight.nav").ephemeris
    t0 = cfg.profile.start_gps_s
    row = search_start_times(eph, cfg.profile, cfg.gnss, t0, t0).iloc[0]
    assert row["vis_below4_tight"] > 0.03
    assert row["min_trk_outside"] >= 4
    assert tj["config"]["profile"]["start_gps_s"] == t0


# --- GNSS realism --------------------------------------------------------------------------


def _wls_spp(eph: pd.DataFrame, iono: dict, t: float, o: pd.DataFrame,
             x0: np.ndarray) -> tuple[np.ndarray, int]:
    """Weighted least squares (weights sin² el): position and clock from pseudoranges,
    broadcast orbit/clock/TGD, Klobuchar and Saastamoinen corrections."""
    sat, P = o["sat"].to_numpy(), o["pr_m"].to_numpy()
    st = transmit_states(eph, sat, np.full(len(o), t), P)
    dts = st.clk_s - group_delay_s(eph, st.row, "1C")
    x = x0.copy()
    for _ in range(10):
        lat, lon, h = lla_from_ecef(x[:3])
        el, az = elevation_azimuth(x[:3], st.r_e_m)
        pred = (geometric_range(st.r_e_m, x[:3]) + x[3] - C_MPS * dts
                + klobuchar_delay(iono["gps_alpha"], iono["gps_beta"], lat, lon, el, az, t)
                + saastamoinen_delay(lat, h, el))
        u = (st.r_e_m - x[:3]) / np.linalg.norm(st.r_e_m - x[:3], axis=1)[:, None]
        H = np.c_[-u, np.ones(len(o))]
        w = np.sin(np.maximum(el, 0.05)) ** 2
        dx = np.linalg.solve(H.T @ (w[:, None] * H), H.T @ (w * (P - pred)))
        x = x + dx
        if np.linalg.norm(dx) < 1e-4:
            break
    return x, len(o)


def test_spp_on_the_rinex_lands_within_10_m(flight: Path, obs: pd.DataFrame,
                                            truth: dict[str, np.ndarray], traj: Trajectory):
    nav = read_nav(flight / "flight.nav")
    assert nav.ephemeris is not None
    lever = SimConfig().gnss.lever_arm_ba_b_m
    tags, t_true = truth["clock_t_tag_s"], truth["clock_t_true_s"]
    groups = obs.groupby("t_gps_s")
    x = np.r_[ecef_from_lla(np.deg2rad(52.3), np.deg2rad(10.5), 0.0), 0.0]
    rows = []
    for k in range(0, len(tags), 4):                    # one epoch a second
        t = float(tags[k])
        o = groups.get_group(t) if t in groups.groups else None
        if o is None or len(o) < 4:
            continue
        x, n = _wls_spp(nav.ephemeris, nav.iono, t, o, x)
        r_true, _ = traj.at([t_true[k]]).lever_arm_ecef(lever)
        err = ned_from_ecef(x[:3], r_true[0])
        rows.append((t - tags[0], n, *err, x[3] / C_MPS - truth["clock_bias_s"][k]))
    a = np.array(rows)
    e3 = np.linalg.norm(a[:, 2:5], axis=1)
    static = a[:, 0] < 60.0
    mean_static = np.linalg.norm(a[static, 2:5].mean(axis=0))
    assert mean_static < 10.0, f"static SPP mean error {mean_static:.1f} m"
    assert np.median(e3[a[:, 1] >= 5]) < 10.0
    # and the receiver clock it estimates is the simulated one (to ~40 ns)
    assert np.median(np.abs(a[:, 5])) < 4e-8


def test_mavpost_spp_on_the_rinex_lands_within_10_m(flight: Path,
                                                    truth: dict[str, np.ndarray],
                                                    traj: Trajectory):
    """mavpost's own SPP (GPS L1 C/A, Klobuchar, Saastamoinen, RAIM) on the files."""
    log = open_log([flight / "flight.obs", flight / "flight.nav"])
    res = spp_log(log)
    ok = res.ok & (res.n_sat >= 5)
    tags, t_true = truth["clock_t_tag_s"], truth["clock_t_true_s"]
    k = np.searchsorted(tags, res.t_gps_s[ok] - 1e-6)
    assert np.allclose(tags[k], res.t_gps_s[ok], atol=1e-6)
    r_true, _ = traj.at(t_true[k]).lever_arm_ecef(SimConfig().gnss.lever_arm_ba_b_m)
    e3 = np.linalg.norm(res.r_e_m[ok] - r_true, axis=1)
    assert ok.sum() > 2000
    assert np.median(e3) < 10.0, f"median 3-D error {np.median(e3):.1f} m"
    assert np.percentile(e3, 95) < 25.0


def test_satellites_tracked_follow_the_bank_angle(obs: pd.DataFrame, traj: Trajectory,
                                                  tj: dict, truth: dict[str, np.ndarray]):
    tags = truth["clock_t_tag_s"]
    n = obs.groupby("t_gps_s").size().reindex(tags, fill_value=0).to_numpy()
    ph = _phase_at(traj, tj, truth["clock_t_true_s"])
    roll = np.abs(np.rad2deg(traj.at(truth["clock_t_true_s"]).euler()[0]))
    tight = ph == "tight_turns"
    level = np.isin(ph, ["accel_decel", "final_straight"])
    assert n[tight].mean() < n[level].mean() - 2.0
    assert n[tight].min() < 4 and (n[tight] < 4).mean() > 0.1
    assert n[~tight & (ph != "static")].min() >= 4
    assert n[roll > 50].mean() < n[roll < 5].mean() - 2.0


def test_carrier_minus_code_drifts_by_twice_the_ionosphere(obs: pd.DataFrame,
                                                          truth: dict[str, np.ndarray]):
    assert (obs["sat"].to_numpy() == truth["gnss_obs_sat"]).all()
    cmc = obs["cp_cyc"].to_numpy() * LAMBDA - obs["pr_m"].to_numpy()
    iono, amb = truth["gnss_obs_iono_m"], truth["gnss_obs_amb_cyc"]
    mp = truth["gnss_obs_mp_phase_m"] - truth["gnss_obs_mp_code_m"]
    df = pd.DataFrame({"sat": obs["sat"], "t": obs["t_gps_s"], "cmc": cmc, "i": iono,
                       "amb": amb, "mp": mp})
    new = (df.groupby("sat")["amb"].diff() != 0) | (df.groupby("sat")["t"].diff() > 0.3)
    df["lock"] = df["sat"] + "/" + new.groupby(df["sat"]).cumsum().astype(str)
    # CMC = −2 I + (N + w) λ + (m_Φ − m_P) + noise: against the true ionosphere, slope 1
    y = df["cmc"] - (df["amb"] + truth["gnss_obs_windup_cyc"]) * LAMBDA - df["mp"]
    slope, icpt = np.polyfit(-2.0 * df["i"], y, 1)
    assert slope == pytest.approx(1.0, abs=0.02) and abs(icpt) < 0.2
    assert 1.0 < (y + 2.0 * df["i"]).std() < 3.5               # code noise 1 m / sin el
    # the drift over each long lock (values about the lock's mean) is −2 ΔI
    g = df.groupby("lock")
    long = g["t"].transform("size") > 400
    assert long.groupby(df["lock"]).first().sum() >= 5
    d_cmc = (df["cmc"] - g["cmc"].transform("mean"))[long]
    d_2i = (-2.0 * (df["i"] - g["i"].transform("mean")))[long]
    d_mp = (df["mp"] - g["mp"].transform("mean"))[long]
    assert np.polyfit(d_2i, d_cmc - d_mp, 1)[0] == pytest.approx(1.0, abs=0.5)
    # and without the multipath truth, the drift between a lock's first and last 10 s
    # agrees with −2 ΔI within the multipath (1.5 m, τ 30 s) and the averaged noise
    ends = (g.tail(40).groupby("lock")[["cmc", "i"]].mean()
            - g.head(40).groupby("lock")[["cmc", "i"]].mean())[g["t"].size() > 400]
    bound = 4.0 * np.sqrt(2.0) * (1.5 + 3.0 / np.sqrt(40))
    assert np.all(np.abs(ends["cmc"] + 2.0 * ends["i"]) < bound)


def test_tdcp_minus_true_range_change_is_at_the_mm_level(obs: pd.DataFrame,
                                                        truth: dict[str, np.ndarray]):
    df = pd.DataFrame({"sat": obs["sat"], "t": obs["t_gps_s"],
                       "L": obs["cp_cyc"].to_numpy() * LAMBDA,
                       "lli": obs["lli"].to_numpy(), "rho": truth["gnss_obs_range_m"],
                       "dts": truth["gnss_obs_sat_clk_s"],
                       "amb": truth["gnss_obs_amb_cyc"],
                       "w": truth["gnss_obs_windup_cyc"] * LAMBDA}).sort_values(["sat", "t"])
    g = df.groupby("sat")
    ok = g["t"].diff().between(0.2, 0.3) & (g["amb"].diff() == 0)
    r_raw = (g["L"].diff() - g["rho"].diff() + C_MPS * g["dts"].diff())[ok]
    r = r_raw - g["w"].diff()[ok]                  # the antenna's wind-up, from the truth
    tt = df["t"][ok]
    # after the clock, as a processor would take it: the median over the satellites
    est = r - r.groupby(tt).transform("median")
    assert est.std() < 0.006
    # the wind-up is nearly common to all satellites (one cycle per turn of the
    # airframe), so the clock estimate takes most of it: its per-epoch part
    common = (r_raw - r).groupby(tt).median()
    assert common.abs().max() > 0.005
    # after the true clock
    dclk = pd.Series(np.diff(truth["clock_bias_s"]) * C_MPS,
                     index=np.round(truth["clock_t_tag_s"][1:] * 4) / 4)
    res = r.to_numpy() - dclk.reindex(np.round(tt.to_numpy() * 4) / 4).to_numpy()
    assert abs(res.mean()) < 0.001 and res.std() < 0.006


def test_doppler_and_phase_rate_share_the_receiver_clock(obs: pd.DataFrame,
                                                         truth: dict[str, np.ndarray]):
    """The Doppler (as range rate, −λD) minus the phase's range change per interval,
    ΔΦλ/Δt, after the true geometry (ρ̇ − Δρ/Δt), is noise only: per observation
    σ² = σ_D² + 2 σ_Φ²/Δt² + 2 σ_m² (1 − e^(−Δt/τ_m))/Δt² = (0.05)² + (0.017)² +
    (0.0044)², i.e. 0.053 m/s; its mean over an epoch's n satellites σ/√n.  A receiver-
    clock term in one and not the other would be common to all satellites: the
    clock's white FM (h0 = 2e-19) is c·√(h0/2/Δt) = 0.19 m/s rms per 0.25 s."""
    cfg = SimConfig().gnss
    dt = 1.0 / cfg.rate_hz
    df = pd.DataFrame({"sat": obs["sat"], "t": obs["t_gps_s"],
                       "rr": -LAMBDA * obs["dop_hz"].to_numpy(),
                       "L": obs["cp_cyc"].to_numpy() * LAMBDA, "rho": truth["gnss_obs_range_m"],
                       "rhod": truth["gnss_obs_range_rate_mps"],
                       "amb": truth["gnss_obs_amb_cyc"]}).sort_values(["sat", "t"])
    g = df.groupby("sat")
    ok = g["t"].diff().between(dt - 1e-3, dt + 1e-3) & (g["amb"].diff() == 0)
    e = (df["rr"] - g["L"].diff() / dt - (df["rhod"] - g["rho"].diff() / dt))[ok]
    tt = df["t"][ok]
    sigma = np.sqrt(cfg.doppler_sigma_mps**2 + 2.0 * cfg.phase_sigma_m**2 / dt**2
                    + 2.0 * cfg.phase_mp_sigma_m**2 * (1.0 - np.exp(-dt / cfg.phase_mp_tau_s))
                    / dt**2)
    assert sigma == pytest.approx(0.053, abs=0.001)
    assert e.size > 15000
    assert e.std() == pytest.approx(sigma, rel=0.05) and abs(e.mean()) < 0.002
    epoch_mean = e.groupby(tt).mean()
    n = e.groupby(tt).size()
    expected = np.sqrt(np.mean(sigma**2 / n))               # ≈ 0.025 m/s here
    assert np.sqrt(np.mean(epoch_mean**2)) == pytest.approx(expected, rel=0.1)


def test_cycle_slips_exist_and_only_80_percent_carry_lli(obs: pd.DataFrame,
                                                        truth: dict[str, np.ndarray]):
    kind, lli = truth["gnss_slip_kind"], truth["gnss_slip_lli"]
    assert (kind == "poisson").sum() >= 3 and (kind == "reacquisition").sum() >= 20
    # a satellite's first lock after the start is an acquisition, not a slip: no LLI
    acq = kind == "acquisition"
    assert acq.sum() >= 1 and not lli[acq].any()
    sat, t = obs["sat"].to_numpy(), obs["t_gps_s"].to_numpy()
    first = pd.Series(t).groupby(sat).min()
    late = first[first > t.min() + 1e-6]
    assert sorted(truth["gnss_slip_sat"][acq]) == sorted(late.index)
    lli = lli[~acq]
    n = len(lli)
    assert abs(lli.mean() - 0.8) < 3.5 * np.sqrt(0.16 / n)
    assert (~lli).sum() > 0
    assert int((obs["lli"].to_numpy() & 1).astype(bool).sum()) == int(lli.sum())
    # an unflagged Poisson slip shows in the phase only: the ambiguity jumps by its cycles
    amb = truth["gnss_obs_amb_cyc"]
    for ts, s, cyc in zip(truth["gnss_slip_t_gps_s"][kind == "poisson"],
                          truth["gnss_slip_sat"][kind == "poisson"],
                          truth["gnss_slip_cycles"][kind == "poisson"], strict=True):
        m = np.flatnonzero(sat == s)
        k = int(np.flatnonzero(np.abs(t[m] - ts) < 1e-6)[0])
        assert amb[m[k]] - amb[m[k - 1]] == cyc != 0


def test_clock_steers_by_1_ms_when_the_bias_crosses(obs: pd.DataFrame,
                                                   truth: dict[str, np.ndarray]):
    b, free, steer = truth["clock_bias_s"], truth["clock_free_bias_s"], truth["clock_steer_s"]
    assert np.all(np.abs(b) <= 1e-3)
    np.testing.assert_allclose(b, free + steer, rtol=0, atol=1e-15)
    jumps = np.flatnonzero(np.diff(steer) != 0) + 1
    # a jump exactly where the unsteered bias would leave ±1 ms, by 1 ms
    would_exceed = np.abs(free[1:] + steer[:-1]) > 1e-3
    np.testing.assert_array_equal(jumps, np.flatnonzero(would_exceed) + 1)
    assert np.all(np.isin(np.round(np.abs(np.diff(steer)[jumps - 1]) * 1e3, 9), [1.0]))
    # the pseudoranges carry that clock: P − ρ + c δt_s − I − T ≈ c δt_r
    e = np.searchsorted(truth["clock_t_tag_s"], obs["t_gps_s"].to_numpy() - 1e-6)
    clk = (obs["pr_m"].to_numpy() - truth["gnss_obs_range_m"]
           + C_MPS * truth["gnss_obs_sat_clk_s"] - truth["gnss_obs_iono_m"]
           - truth["gnss_obs_tropo_m"])
    assert np.median(np.abs(clk - C_MPS * b[e])) < 3.0


# --- world and laser ---------------------------------------------------------------------------


def test_moving_obstacle_crosses_the_path_once_when_the_aircraft_is_near(
        truth: dict[str, np.ndarray], tj: dict, traj: Trajectory):
    mov = tj["world"]["moving"]
    assert len(mov) == 1
    o = tj["world"]["origin"]
    origin = (np.deg2rad(o["lat_deg"]), np.deg2rad(o["lon_deg"]), o["h_m"])
    r0 = ecef_from_lla(*origin)
    t = truth["moving_t_gps_s"]
    s = traj.at(t)
    r_w = ned_from_ecef(ecef_from_lla(s.lat_rad, s.lon_rad, s.h_m), r0)
    p = truth["moving_p_w_m"]
    d = np.linalg.norm(p - r_w, axis=1)
    k = int(np.argmin(d))
    assert d[k] < 30.0                                     # it passes within 30 m
    near = d < 150.0
    assert np.count_nonzero(np.diff(near.astype(int)) == 1) == 1   # once
    # its track crosses the flight path's corridor (20 m) at a time the aircraft is near
    path = r_w[:, :2]
    lateral = np.array([np.min(np.hypot(*(path - q[:2]).T)) for q in p])
    crossing = np.flatnonzero(lateral < 20.0)
    assert crossing.size and np.min(np.abs(t[crossing] - t[k])) < 10.0
    # and the laser sees it coming before the closest approach
    seen = np.flatnonzero((truth["laser_obstacle_id"] == mov[0]["id"]).any(axis=1))
    assert seen.size >= 10 and t[seen].min() < t[k] - 5.0


def test_laser_ranges_match_the_geometry(mcap_log: FlightLog, truth: dict[str, np.ndarray],
                                         tj: dict):
    log = mcap_log
    scans = log.laser
    assert scans is not None and scans.ranges_m.shape[1] == 91
    r_true = truth["laser_range_m"].astype(np.float64)
    hit = r_true <= 730.0
    assert np.array_equal(np.isfinite(scans.ranges_m), hit)
    err = (scans.ranges_m - r_true)[hit]
    assert err.std() == pytest.approx(0.1, rel=0.1) and abs(err.mean()) < 0.01
    # cylinder hits lie on the cylinders' surfaces: origin + range × beam direction
    t_tr = truth["traj_t_gps_s"]
    idx = np.searchsorted(t_tr, scans.t_gps_s - 1e-6)
    assert np.allclose(t_tr[idx], scans.t_gps_s, atol=1e-6)
    o = tj["world"]["origin"]
    C_nb = C_from_quat(truth["traj_q_nb"][idx])
    Cwn = C_wn((np.deg2rad(o["lat_deg"]), np.deg2rad(o["lon_deg"]), o["h_m"]),
               truth["traj_lat_rad"][idx], truth["traj_lon_rad"][idx])
    C_bl = np.asarray(log.meta.C_bl)
    a = scans.angles_rad
    d_l = np.stack([np.cos(a), -np.sin(a), np.zeros_like(a)], axis=-1)
    cyl = {c["id"]: c for c in tj["world"]["cylinders"]}
    ids = truth["laser_obstacle_id"]
    n_checked = 0
    for i, j in zip(*np.nonzero(hit & np.isin(ids, list(cyl))), strict=True):
        d_w = Cwn[i] @ C_nb[i] @ C_bl @ d_l[j]
        p = truth["laser_origin_w_m"][i] + scans.ranges_m[i, j] * d_w
        c = cyl[int(ids[i, j])]
        radial = np.hypot(p[0] - c["north_m"], p[1] - c["east_m"])
        on_side = abs(radial - c["radius_m"]) < 0.5
        on_top = abs(-p[2] - c["height_m"]) < 0.5 and radial <= c["radius_m"] + 0.5
        assert on_side or on_top, (i, j, radial, c)
        n_checked += 1
    assert n_checked > 100


# --- inspect -------------------------------------------------------------------------------------


def test_inspect_lists_every_channel_with_the_spec_rates(flight: Path):
    res = CliRunner().invoke(cli, ["inspect", "--json", str(flight / "flight.mcap"),
                                   str(flight / "flight.obs"), str(flight / "reference.csv")])
    assert res.exit_code == 0, res.output
    files = {Path(f["path"]).name: f for f in json.loads(res.stdout)["files"]}
    ch = files["flight.mcap"]["channels"]
    assert set(ch) >= {"imu", "laser", "reference"}
    for name, rate in (("imu", 100.0), ("laser", 10.0), ("reference", 50.0)):
        assert ch[name]["rate_hz"] == pytest.approx(rate, rel=1e-4), name
        assert ch[name]["gaps"]["count"] == 0
    assert ch["imu"]["temp_degc"]["min"] == pytest.approx(15.0, abs=0.6)   # 0.1 °C noise
    assert ch["laser"]["beams"] == 91 and ch["laser"]["max_range_m"] == 730.0
    g = files["flight.obs"]["channels"]["gnss_obs"]
    assert g["rate_hz"] == pytest.approx(4.0) and g["systems"] == ["G"]
    assert g["obs_types"]["G"] == ["C1C", "L1C", "D1C", "S1C"]
    assert files["reference.csv"]["solutions"]["reference"]["rate_hz"] == pytest.approx(
        50.0, rel=1e-4)


# --- revision 2: what a real log holds, and the effects an audit found missing ---------------

ENVIRONMENT_WORDS = ("seed", "klobuchar", "tropo_scale", "slip_rate", "lli_probability",
                     "code_mp", "phase_mp", "sisre", "orbit_", "cn0_", "steer", "bias_init",
                     "freq_offset_init", "temp_start", "temp_end", "temp_tau",
                     "elev_mask_antenna", "iono_random", "forced_slips", "config")


def _strings(x: object) -> list[str]:
    """Every key and string value in a nested structure, lower case."""
    if isinstance(x, dict):
        return [s for k, v in x.items() for s in (str(k).lower(), *_strings(v))]
    if isinstance(x, list | tuple):
        return [s for v in x for s in _strings(v)]
    return [str(x).lower()] if isinstance(x, str) else []


def test_the_log_holds_no_seed_configuration_or_environment(flight: Path,
                                                            mcap_log: FlightLog):
    """What processing can read (the log: flight.mcap, flight.obs, flight.nav,
    reference.csv, by any entry point: the folder, each file, the MCAP reader, inspect)
    holds the datasheet figures and mountings but not the seed, the simulator's
    configuration or the environment's figures; those are in the truth files only."""
    from dataclasses import asdict

    from mavpost.fileio import jsonable
    from mavpost.sim.flight import LOG_SPECS

    folder = open_log([flight])
    skipped = {Path(p).name for p in folder.meta.extra.get("skipped_files", [])}
    assert {"truth.npz", "truth.json", "config.toml"} <= skipped
    logs = [folder, open_log([flight / n for n in ("flight.obs", "flight.nav",
                                                   "reference.csv")]), mcap_log]
    for log in logs:
        meta = jsonable(asdict(log.meta), "meta")
        extra = {k: v for k, v in meta.get("extra", {}).items() if k != "skipped_files"}
        words = _strings({k: v for k, v in meta.items() if k != "extra"}) + _strings(extra)
        for bad in ENVIRONMENT_WORDS:
            assert not any(bad in w for w in words), (bad, [w for w in words if bad in w])
        for key in log.meta.sensor_specs:
            sec, name = key.split(".", 1)
            assert sec in ("reference", "laser") or name in LOG_SPECS.get(sec, ()) or \
                name.startswith("acc_range_"), key
    specs = logs[2].meta.sensor_specs
    for key in ("imu.gyro_noise_dps_rthz", "imu.acc_bias_mg", "imu.gyro_gm_tau_s",
                "imu.acc_range_z_g", "gnss.code_sigma_zenith_m", "gnss.phase_sigma_m",
                "gnss.doppler_sigma_mps", "reference.pos_sigma_m", "laser.max_range_m"):
        assert key in specs, key
    # the bytes of the log files do not name them either (MCAP: every record decoded)
    from mcap.reader import make_reader
    with open(flight / "flight.mcap", "rb") as f:
        reader = make_reader(f)
        texts = [json.dumps({"name": m.name, "metadata": dict(m.metadata)})
                 for m in reader.iter_metadata()]
        texts += [json.dumps(dict(s.metadata)) for s in reader.get_summary().channels.values()]
    texts += [(flight / n).read_text() for n in ("flight.obs", "flight.nav")]
    texts.append((flight / "reference.csv").read_text().split("\n", 2)[0])
    for text in texts:
        low = text.lower()
        assert "seed" not in low and "klobuchar_scale" not in low and "sisre" not in low
    # and the truth files have them
    tj = json.loads((flight / "truth.json").read_text())
    assert tj["seed"] == 1 and tj["environment"]["gnss.iono_klobuchar_scale"] == 1.3
    assert tj["environment"]["gnss.sisre_sigma_m"] == 0.6


def test_georinex_reads_every_record_of_both_rinex_files(flight: Path, obs: pd.DataFrame):
    """An independent RINEX reader (georinex) reads every navigation record with every
    field, and the observations as mavpost wrote them (the first minute: georinex
    takes minutes for the whole file)."""
    import warnings

    georinex = pytest.importorskip("georinex")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = georinex.load(flight / "flight.nav")
        t0 = datetime_from_gps(float(obs["t_gps_s"].iloc[0])).replace(tzinfo=None)
        gobs = georinex.load(flight / "flight.obs", tlim=(t0 - dt.timedelta(seconds=1),
                                                          t0 + dt.timedelta(seconds=59.9)))
    obs = obs[obs["t_gps_s"] < obs["t_gps_s"].iloc[0] + 59.9]
    eph = read_nav(flight / "flight.nav").ephemeris
    assert eph is not None
    for _, row in eph.iterrows():
        rec = nav.sel(sv=row["sat"]).dropna("time", how="all", subset=["SVclockBias"])
        assert rec.sizes["time"] == 1, row["sat"]
        values = rec.isel(time=0)
        for name in ("SVclockBias", "Crs", "DeltaN", "M0", "Cuc", "Eccentricity", "Cus",
                     "sqrtA", "Toe", "Cic", "Omega0", "Cis", "Io", "Crc", "omega",
                     "OmegaDot", "IDOT", "CodesL2", "GPSWeek", "L2Pflag", "SVacc",
                     "health", "TGD", "IODC", "TransTime", "FitIntvl"):
            assert np.isfinite(float(values[name])), (row["sat"], name)
        assert float(values["sqrtA"]) == pytest.approx(row["sqrt_a_sqrtm"], rel=1e-12)
        assert float(values["CodesL2"]) == 1.0 and float(values["L2Pflag"]) == 0.0
    header = georinex.rinexheader(flight / "flight.obs")
    assert header["MARKER TYPE"].strip() == "AIRBORNE"
    assert int(header["LEAP SECONDS"][:6]) == 18
    c1c = gobs["C1C"].values
    assert int(np.isfinite(c1c).sum()) == len(obs)
    t = (gobs.time.values - np.datetime64("1980-01-06T00:00:00")) / np.timedelta64(1, "us")
    k = {s: i for i, s in enumerate(gobs.sv.values)}
    ti = np.searchsorted(t * 1e-6, obs["t_gps_s"].to_numpy() - 1e-4)
    np.testing.assert_allclose(c1c[ti, [k[s] for s in obs["sat"]]], obs["pr_m"], rtol=0,
                               atol=1e-6)


def test_satellites_fly_orbits_and_clocks_off_the_broadcast_ones(flight: Path,
                                                                  truth: dict[str, np.ndarray],
                                                                  obs: pd.DataFrame,
                                                                  traj: Trajectory):
    """flight.nav is the real broadcast ephemeris; the satellites' true positions and
    clocks (truth.npz) differ from it by the spec's signal-in-space range error
    (0.6 m, τ = 1 h): the broadcast-minus-true range error, computed here from the
    navigation file and the truth trajectory, is the truth file's, of that size,
    different per satellite, smooth at the epochs, and left in the pseudoranges."""
    nav = read_nav(flight / "flight.nav")
    assert nav.ephemeris is not None
    sat, t = obs["sat"].to_numpy(), obs["t_gps_s"].to_numpy()
    tags, bias = truth["clock_t_tag_s"], truth["clock_bias_s"]
    k = np.searchsorted(tags, t - 1e-6)
    r_rcv, _ = traj.at(truth["clock_t_true_s"][k]).lever_arm_ecef(SimConfig().gnss.lever_arm_ba_b_m)
    st = transmit_states(nav.ephemeris, sat, t, obs["pr_m"].to_numpy())
    dts_bc = st.clk_s - group_delay_s(nav.ephemeris, st.row, "1C")
    model_bc = geometric_range(st.r_e_m, r_rcv) - C_MPS * dts_bc
    model_true = truth["gnss_obs_range_m"] - C_MPS * truth["gnss_obs_sat_clk_s"]
    err = model_bc - model_true
    np.testing.assert_allclose(err, truth["gnss_obs_sisre_range_m"], rtol=0, atol=0.05)
    rms = np.sqrt(np.mean(err**2))
    assert 0.2 < rms < 1.2, rms
    # per satellite a different, slowly varying error (τ = 1 h over a 14-min flight)
    df = pd.DataFrame({"sat": sat, "t": t, "e": truth["gnss_obs_sisre_range_m"]})
    per_sat = df.groupby("sat")["e"].agg(["mean", "std"])
    assert per_sat["mean"].abs().max() > 0.1 and (per_sat["std"] < 0.6).all()
    d = df.sort_values(["sat", "t"])
    dd = d.groupby("sat")["e"].diff().diff()
    regular = (d.groupby("sat")["t"].diff().round(6) == 0.25) & (
        d.groupby("sat")["t"].diff(2).round(6) == 0.5)
    assert dd[regular].abs().max() < 1e-4       # smooth: no white steps of 7 mm
    # the process's knots: a SISRE of the spec's size over the constellation
    rac, clk = truth["gnss_orbit_rac_m"], truth["gnss_orbit_clk_m"]
    sisre = np.sqrt((0.98 * rac[..., 0] - clk) ** 2 + (rac[..., 1] ** 2 + rac[..., 2] ** 2) / 49)
    assert 0.4 < np.sqrt(np.mean(sisre**2)) < 0.85
    # and the pseudoranges carry it: P − broadcast model − c δt_r − I − T − m_P = −err + ε
    res = (obs["pr_m"].to_numpy() - model_bc - C_MPS * bias[k] - truth["gnss_obs_iono_m"]
           - truth["gnss_obs_tropo_m"] - truth["gnss_obs_mp_code_m"])
    assert abs(np.median(res + err)) < 0.05 and 0.9 < np.std(res + err) < 2.5


def _grid_index(truth: dict[str, np.ndarray], obs: pd.DataFrame) -> tuple[np.ndarray, ...]:
    """(epoch, column) of each observation row in the truth's epoch × satellite grid."""
    e = np.searchsorted(truth["clock_t_tag_s"], obs["t_gps_s"].to_numpy() - 1e-6)
    col = {s: j for j, s in enumerate(truth["gnss_sats"])}
    return e, np.array([col[s] for s in obs["sat"]])


def test_cn0_fades_and_is_no_clean_attitude_sensor(obs: pd.DataFrame,
                                                  truth: dict[str, np.ndarray]):
    """C/N0 minus the antenna gain pattern (at the true antenna-frame elevation) is the
    spec's fading (Gauss-Markov, 2 dB, τ = 5 s) plus 0.5 dB white noise: its variance,
    and its autocorrelation at lags of 1–4 s, give σ and τ back; and inverting C/N0 for
    the antenna elevation is off by many degrees."""
    e, c = _grid_index(truth, obs)
    el_a = truth["gnss_el_antenna_rad"][e, c].astype(np.float64)
    r = obs["cn0_dbhz"].to_numpy() - (47.0 - 12.0 * (1.0 - np.sin(el_a)))
    assert abs(r.mean()) < 0.3
    assert r.std() == pytest.approx(np.hypot(2.0, 0.5), rel=0.1)
    df = pd.DataFrame({"sat": obs["sat"].to_numpy(), "k": e, "r": r - r.mean()})
    wide = df.pivot(index="k", columns="sat", values="r").reindex(
        np.arange(truth["clock_t_tag_s"].size))
    x = wide.to_numpy()

    def autocov(lag: int) -> float:
        p = x[lag:] * x[:-lag] if lag else x * x
        return float(np.nanmean(p))

    c0 = autocov(0)
    taus = []
    for lag_s in (1.0, 2.0, 4.0):
        rho = autocov(int(lag_s * 4)) / c0           # = (4 / 4.25) exp(−L / τ)
        taus.append(-lag_s / np.log(rho * 4.25 / 4.0))
    assert np.median(taus) == pytest.approx(5.0, rel=0.25), taus
    # fading share of the variance: the jump from lag 0 to lag 0.25 s is the white part
    white = c0 - autocov(1) / np.exp(-0.25 / 5.0)
    assert np.sqrt(max(white, 0.0)) == pytest.approx(0.5, abs=0.25)
    sin_hat = np.clip(1.0 - (47.0 - obs["cn0_dbhz"].to_numpy()) / 12.0, -1.0, 1.0)
    el_err = np.rad2deg(np.arcsin(sin_hat) - el_a)
    assert np.sqrt(np.mean(el_err**2)) > 6.0


def test_phase_winds_up_one_cycle_per_turn_of_the_airframe(obs: pd.DataFrame,
                                                           truth: dict[str, np.ndarray],
                                                           traj: Trajectory, tj: dict):
    """The carrier phase holds the wind-up of the RHCP antenna turning with the
    airframe.  For a level antenna the receiver's part is the closed form ψ / 2π (ψ the
    heading): at every level epoch the wind-up minus that of the same antenna facing
    north is ψ / 2π (mod 1), and between the static start and the final straight the
    wind-up changed by the whole heading change / 2π (several turns: the aircraft
    circled) plus the slow change of the north-facing antenna's (the satellite's yaw
    and the geometry)."""
    from mavpost.geo.frames import C_en
    from mavpost.sim.windup import satellite_axes_e, sun_direction_e, windup_angle_cyc

    lever = SimConfig().gnss.lever_arm_ba_b_m
    sat, t = obs["sat"].to_numpy(), obs["t_gps_s"].to_numpy()
    w = truth["gnss_obs_windup_cyc"]
    k_ep = np.searchsorted(truth["clock_t_tag_s"], t - 1e-6)
    t_rx = truth["clock_t_true_s"][k_ep]
    psi = np.unwrap(traj.euler()[2])
    heading = np.interp(t_rx, truth["traj_t_gps_s"], psi)
    s_at = traj.at(t_rx)
    roll, pitch = s_at.euler()[:2]

    def north_facing(rows: np.ndarray) -> np.ndarray:
        """Wind-up of a level antenna facing north at the antenna's place (cycles)."""
        r_a, _ = traj.at(t_rx[rows]).lever_arm_ecef(lever)
        r_s = truth["gnss_obs_sat_r_e_m"][rows]
        kk = (r_a - r_s) / np.linalg.norm(r_a - r_s, axis=1)[:, None]
        x_s, y_s = satellite_axes_e(r_s, sun_direction_e(t_rx[rows]))
        C = C_en(s_at.lat_rad[rows], s_at.lon_rad[rows])
        return windup_angle_cyc(kk, x_s, y_s, C[:, :, 0], -C[:, :, 1])

    level = np.flatnonzero((np.abs(roll) < np.deg2rad(0.5)) & (np.abs(pitch) < np.deg2rad(3)))
    assert level.size > 3000
    d = w[level] - north_facing(level) - heading[level] / (2.0 * np.pi)
    assert np.max(np.abs(d - np.round(d))) < 0.01
    ph = tj["phase_intervals_gps_s"]
    checked = 0
    for s in np.unique(sat):
        m = np.flatnonzero(sat == s)
        ia = m[np.argmin(np.abs(t[m] - (ph["static"][0] + 30.0)))]
        ib = m[np.argmin(np.abs(t[m] - 0.5 * sum(ph["final_straight"])))]
        if not (t[ia] < ph["static"][1] and t[ib] > ph["final_straight"][0]):
            continue
        rows = np.arange(ia, ib + 1)
        rows = rows[sat[rows] == s]
        ref = np.unwrap(north_facing(rows), period=1.0)
        expected = (heading[ib] - heading[ia]) / (2.0 * np.pi) + ref[-1] - ref[0]
        assert w[ib] - w[ia] == pytest.approx(expected, abs=0.01), s
        checked += 1
    assert checked >= 4
    assert abs(psi[-1] - psi[0]) > 2.0 * np.pi                  # the airframe turned round


def test_temperature_is_logged_with_noise_and_resolution(mcap_log: FlightLog,
                                                         truth: dict[str, np.ndarray]):
    log = mcap_log
    assert log.imu is not None
    temp = log.imu["temp_degc"].to_numpy()
    lsb = temp / 0.0625
    np.testing.assert_array_equal(lsb, np.round(lsb))
    k = np.searchsorted(log.imu["t_gps_s"].to_numpy(), truth["imu_t_gps_s"] - 1e-6)
    e = temp[k] - truth["imu_temp_degc"]
    assert e.std() == pytest.approx(np.sqrt(0.1**2 + 0.0625**2 / 12.0), rel=0.05)
    assert abs(e.mean()) < 0.005


# --- the robustness variant ------------------------------------------------------------------


def test_variant_flight_has_a_clock_jump_and_unflagged_in_lock_slips(variant_flight: Path):
    """sample_data/variant_clock_jump_slips.toml: the receiver steers its clock by 1 ms
    once (code and phase jump by c·1 ms together, the Doppler does not, no LLI), and the
    forced slips are in lock without LLI, with the phase jumping by their cycles."""
    o = read_obs(variant_flight / "flight.obs").gnss_obs
    assert o is not None
    with np.load(variant_flight / "truth.npz") as z:
        tr = {k: z[k] for k in z.files}
    tj = json.loads((variant_flight / "truth.json").read_text())
    assert "seed" not in (variant_flight / "flight.obs").read_text().lower()
    jumps = tj["clock"]["jumps_gps_s"]
    assert len(jumps) == 1
    df = pd.DataFrame({"sat": o["sat"], "t": o["t_gps_s"], "P": o["pr_m"],
                       "L": o["cp_cyc"].to_numpy() * LAMBDA, "D": o["dop_hz"],
                       "lli": o["lli"], "rho": tr["gnss_obs_range_m"],
                       "rhod": tr["gnss_obs_range_rate_mps"], "dts": tr["gnss_obs_sat_clk_s"],
                       "w": tr["gnss_obs_windup_cyc"] * LAMBDA}).sort_values(["sat", "t"])
    g = df.groupby("sat")
    same = g["t"].diff().round(6) == 0.25
    geo = g["rho"].diff() - C_MPS * g["dts"].diff()
    at_jump = same & np.isclose(df["t"], jumps[0], rtol=0, atol=1e-6)
    assert at_jump.sum() >= 3
    bias = pd.Series(tr["clock_bias_s"], index=np.round(tr["clock_t_tag_s"] * 4) / 4)
    dclk = C_MPS * bias.diff()
    d_jump = float(dclk[round(jumps[0] * 4) / 4])
    assert abs(d_jump + C_MPS * 1e-3) < 10.0          # −1 ms, plus 0.25 s of clock drift
    for col, tol in (("P", 6.0), ("L", 0.05)):
        step = (g[col].diff() - geo)[at_jump]
        assert np.all(np.abs(step - d_jump) < tol), (col, (step - d_jump).tolist())
    # the Doppler has no step: its change is the true range rate's (± noise, clock)
    d_rr = (-LAMBDA * g["D"].diff() - g["rhod"].diff())[at_jump]
    assert np.all(np.abs(d_rr) < 1.0), d_rr.tolist()
    assert (df["lli"][at_jump] == 0).all()
    kind = tr["gnss_slip_kind"]
    forced = kind == "forced"
    assert forced.sum() == 3
    for ts, s, cyc in zip(tr["gnss_slip_t_gps_s"][forced], tr["gnss_slip_sat"][forced],
                          tr["gnss_slip_cycles"][forced], strict=True):
        row = df[(df["sat"] == s) & np.isclose(df["t"], ts, rtol=0, atol=1e-6)].index[0]
        assert same[row] and df.loc[row, "lli"] == 0
        tdcp = (g["L"].diff() - geo - g["w"].diff())[row] - dclk[round(ts * 4) / 4]
        assert tdcp == pytest.approx(cyc * LAMBDA, abs=0.03), (s, cyc)
