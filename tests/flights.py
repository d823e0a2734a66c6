"""Simulated flights for tests: the sample flight regenerated, the robustness variant,
and how two simulated flights are compared across machines.

Fixtures (session-scoped: each flight is simulated once per test run, whichever modules
ask for it; ``tests/conftest.py`` makes them available to every test module)::

    def test_filter_survives_the_clock_jump(variant_flight):
        log = open_log([variant_flight / "flight.mcap", variant_flight / "flight.obs",
                        variant_flight / "flight.nav"])

* ``sample_flight`` — the bundled sample flight simulated afresh (default configuration,
  seed 1), about 20 s.
* ``variant_flight`` — ``sample_data/variant_clock_jump_slips.toml`` (seed 1): a
  5.5-minute version of the sample flight's profile with a forced 1 ms receiver clock
  jump and in-lock cycle slips without loss-of-lock flags; what the events are and when
  is in its ``truth.json`` (``clock.jumps_gps_s``, slips of kind ``"forced"`` in
  ``truth.npz``), about 8 s.

:func:`assert_same_flight` states what "the same flight" means on another CPU.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from mavpost.formats.mcap import read_mcap
from mavpost.formats.rinex import read_obs
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.geo.rotations import angle_wrap, euler_from_quat
from mavpost.gnss.ephemeris import F_L1_HZ
from mavpost.log import FlightLog
from mavpost.sim.config import SimConfig, load_config
from mavpost.sim.flight import simulate_flight
from mavpost.sim.gnss_model import RANGE_RATE_STEP_S

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
VARIANT_CONFIG = SAMPLE / "variant_clock_jump_slips.toml"
BYTE_IDENTICAL = ("flight.nav", "config.toml")
"""Files whose bytes do not depend on the CPU: formatted from the configuration and from
the broadcast records' decimal digits, with no arithmetic in between."""
ULPS = 16
"""Float-format part of the tolerance: this many units in the last place of the
magnitudes a value is computed from (vectorised math and BLAS kernels differ between
CPUs in the last bits)."""
NOISE_SHARE = 1e-6
"""Physics part of the tolerance: this share of the noise σ of the measurement a value
belongs to — a difference that cannot change any processing result."""

_CACHE: dict[str, Path] = {}


def _simulate(name: str, tmp: pytest.TempPathFactory, cfg: SimConfig) -> Path:
    if name not in _CACHE:
        out = tmp.mktemp(name)
        simulate_flight(cfg, 1, out, progress=False)
        _CACHE[name] = out
    return _CACHE[name]


@pytest.fixture(scope="session")
def sample_flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample flight simulated afresh (default configuration, seed 1)."""
    # The simulator reads the real broadcast ephemeris from the shared data where it is
    # there, else the sample flight's own flight.nav (the same records).
    return _simulate("sample_flight", tmp_path_factory, SimConfig())


@pytest.fixture(scope="session")
def variant_flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robustness variant (clock jump, unflagged in-lock slips), seed 1."""
    return _simulate("variant_flight", tmp_path_factory, load_config(VARIANT_CONFIG))


# --- the same flight on another machine ------------------------------------------------------

_GYRO_SIGMA = 0.1 * np.pi / 180.0 * 10.0          # 0.1 °/s/√Hz at 100 Hz, rad/s
_ACC_SIGMA = 150e-6 * 9.80665 * 10.0              # 150 µg/√Hz at 100 Hz, m/s²
_PHASE_SIGMA_M = 0.003
_LAMBDA_M = 299792458.0 / F_L1_HZ
_REF_POS_RAD = 0.02 / 6.4e6
_DEG = np.pi / 180.0
NOISE_FLOORS: dict[str, float] = {
    "traj_lat_rad": _REF_POS_RAD, "traj_lon_rad": _REF_POS_RAD, "traj_h_m": 0.02,
    "traj_v_eb_n": 0.01, "traj_q_nb": 0.02 * _DEG, "traj_omega_ib_b": _GYRO_SIGMA,
    "traj_f_ib_b": _ACC_SIGMA, "imu_temp_degc": 0.1, "imu_gyro_bias_rps": _GYRO_SIGMA,
    "imu_gyro_bias_gm_rps": _GYRO_SIGMA, "imu_acc_bias_mps2": _ACC_SIGMA,
    "imu_acc_bias_gm_mps2": _ACC_SIGMA, "clock_bias_s": _PHASE_SIGMA_M / 299792458.0,
    "clock_free_bias_s": _PHASE_SIGMA_M / 299792458.0, "clock_drift_sps": 0.05 / 299792458.0,
    "gnss_obs_range_m": _PHASE_SIGMA_M, "gnss_obs_range_rate_mps": 0.05,
    "gnss_obs_iono_m": _PHASE_SIGMA_M, "gnss_obs_tropo_m": _PHASE_SIGMA_M,
    "gnss_obs_mp_code_m": 1.0, "gnss_obs_mp_phase_m": _PHASE_SIGMA_M,
    "gnss_obs_windup_cyc": _PHASE_SIGMA_M / _LAMBDA_M, "gnss_obs_sisre_range_m": 1.0,
    "gnss_obs_sat_clk_s": _PHASE_SIGMA_M / 299792458.0, "gnss_obs_sat_r_e_m": 1.0,
    "gnss_obs_cn0_fading_db": 0.5, "gnss_orbit_rac_m": 1.0, "gnss_orbit_clk_m": 1.0,
    "gnss_elev_rad": 0.1 * _DEG, "gnss_el_antenna_rad": 0.1 * _DEG,
    "laser_range_m": 0.1, "laser_origin_w_m": 0.02, "moving_p_w_m": 0.02,
}
"""The noise σ each truth array is compared against (:data:`NOISE_SHARE` of it)."""
SCALES = {"gnss_obs_range_rate_mps": 3e7 / (2.0 * RANGE_RATE_STEP_S),
          "gnss_obs_sisre_range_m": 3e7}
"""Magnitudes a value is computed from when they exceed the value's own (a range rate
is a difference of ~2e7 m ranges over 2 h; the range error a difference of ranges)."""


def tolerance(key: str, ref: np.ndarray) -> float:
    """Absolute tolerance of a float array (see :data:`ULPS`, :data:`NOISE_SHARE`)."""
    finite = np.abs(ref[np.isfinite(ref)])
    scale = max(float(finite.max()) if finite.size else 0.0, SCALES.get(key, 0.0))
    return max(ULPS * float(np.finfo(ref.dtype).eps) * scale,
               NOISE_SHARE * NOISE_FLOORS.get(key, 0.0))


def _close(a: np.ndarray, b: np.ndarray, key: str) -> None:
    if a.dtype.kind in "fc":
        np.testing.assert_allclose(a, b, rtol=0, atol=tolerance(key, b), err_msg=key)
    else:
        np.testing.assert_array_equal(a, b, err_msg=key)


def _json_close(a: Any, b: Any, where: str) -> None:
    """JSON values equal, floats to 16 ulps of their magnitude (plus 1e-12 absolute)."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert sorted(a) == sorted(b), where
        for k in a:
            _json_close(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _json_close(x, y, f"{where}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert abs(a - b) <= ULPS * 2.3e-16 * max(abs(a), abs(b)) + 1e-12, (where, a, b)
    else:
        assert a == b, where


def assert_same_flight(a: Path, b: Path) -> None:
    """Two simulated flights are the same flight.

    What the simulator guarantees (sample_data/README.md): on one machine and software
    stack the same seed and configuration give byte-identical files.  On another CPU
    (vectorised math and BLAS kernels differ in the last bits) ``flight.nav`` and
    ``config.toml`` are still byte-identical, integer, boolean and text data are equal,
    and floats agree to :func:`tolerance`: the larger of 16 ulps of the magnitudes they
    are computed from and a millionth of their measurement's noise σ.  RINEX
    observations are written with three decimals, so they agree to one unit of the
    third decimal (a last-bit difference can move a rounding).
    """
    for name in BYTE_IDENTICAL:
        assert (a / name).read_bytes() == (b / name).read_bytes(), f"{name} differs"
    oa, ob = read_obs(a / "flight.obs").gnss_obs, read_obs(b / "flight.obs").gnss_obs
    assert oa is not None and ob is not None and len(oa) == len(ob)
    for c in ("t_gps_s", "sat", "signal", "lli", "ssi"):
        np.testing.assert_array_equal(oa[c].to_numpy(), ob[c].to_numpy(), err_msg=c)
    for c in ("pr_m", "cp_cyc", "dop_hz", "cn0_dbhz"):
        np.testing.assert_allclose(oa[c], ob[c], rtol=0, atol=1e-3 + 1e-7, err_msg=c)
    ra, rb = read_solution_csv(a / "reference.csv"), read_solution_csv(b / "reference.csv")
    la, _ = read_mcap(a / "flight.mcap")
    lb, _ = read_mcap(b / "flight.mcap")
    assert la.reference is not None and lb.reference is not None
    for sa, sb in ((ra.table, rb.table), (la.reference.table, lb.reference.table)):
        assert list(sa.columns) == list(sb.columns)
        for c in sa.columns:
            x, y = sa[c].to_numpy(float), sb[c].to_numpy(float)
            _close_floor(x, y, _reference_sigma(str(c)), f"reference {c}")
    assert la.imu is not None and lb.imu is not None
    assert list(la.imu.columns) == list(lb.imu.columns)
    for c in la.imu.columns:
        x, y = la.imu[c].to_numpy(), lb.imu[c].to_numpy()
        if x.dtype.kind != "f":
            np.testing.assert_array_equal(x, y, err_msg=c)
            continue
        floor = _GYRO_SIGMA if "gyro" in c else _ACC_SIGMA if "acc" in c else 0.1
        _close_floor(x, y, floor, f"imu {c}")
    assert la.laser is not None and lb.laser is not None
    np.testing.assert_array_equal(np.isfinite(la.laser.ranges_m), np.isfinite(lb.laser.ranges_m))
    _close_floor(np.nan_to_num(la.laser.ranges_m, posinf=0.0),
                 np.nan_to_num(lb.laser.ranges_m, posinf=0.0), 0.1, "laser")
    assert dataclasses.replace(la.meta, sources=()) == dataclasses.replace(lb.meta, sources=())
    with np.load(a / "truth.npz") as za, np.load(b / "truth.npz") as zb:
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            _close(za[k], zb[k], k)
    _json_close(json.loads((a / "truth.json").read_text()),
                json.loads((b / "truth.json").read_text()), "truth.json")


def _close_floor(x: np.ndarray, y: np.ndarray, sigma: float, what: str) -> None:
    finite = np.abs(y[np.isfinite(y)])
    scale = float(finite.max()) if finite.size else 0.0
    atol = max(ULPS * float(np.finfo(np.float64).eps) * scale, NOISE_SHARE * sigma)
    np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=what)


def _reference_sigma(column: str) -> float:
    """The reference system's noise in a solution column's unit (2 cm, 1 cm/s, 0.02°)."""
    if column.startswith(("lat_", "lon_")) and column.endswith(("_deg", "_rad")):
        return 0.02 / 111e3 if column.endswith("_deg") else _REF_POS_RAD
    if column.endswith("_deg"):
        return 0.02
    return 0.01 if "mps" in column else 0.02


def truth_errors(tab: pd.DataFrame, truth: Any, t_from: float) -> dict[str, np.ndarray]:
    """A filter solution minus a simulated flight's truth (``truth.npz`` arrays ``traj_*``),
    at the truth's times after ``t_from`` s from its start that the solution holds within
    1 ms: attitude errors ``att_deg`` (N, 3) roll/pitch/yaw wrapped to (−180, 180], their
    1σ ``att_sigma_deg``, ``vel`` (N, 3) NED m/s and ``vel_sigma``, ``pos`` (N, 3) NED m
    and ``pos_sigma``."""
    tt = truth["traj_t_gps_s"]
    ts = tab["t_gps_s"].to_numpy()
    j = np.clip(np.searchsorted(ts, tt - 1e-4), 0, ts.size - 1)
    ok = (np.abs(ts[j] - tt) < 1e-3) & (tt - tt[0] >= t_from)
    s, k = tab.iloc[j[ok]], np.flatnonzero(ok)
    r, p, y = euler_from_quat(truth["traj_q_nb"][k])
    est = s[["roll_rad", "pitch_rad", "yaw_rad"]].to_numpy()
    lat, lon = truth["traj_lat_rad"][k], truth["traj_lon_rad"][k]
    d_e = (np.asarray(ecef_from_lla(s["lat_rad"], s["lon_rad"], s["h_m"]))
           - np.asarray(ecef_from_lla(lat, lon, truth["traj_h_m"][k])))
    return {
        "att_deg": np.degrees(angle_wrap(est - np.stack([r, p, y], axis=1))),
        "att_sigma_deg": np.degrees(s[["roll_sigma_rad", "pitch_sigma_rad",
                                       "yaw_sigma_rad"]].to_numpy()),
        "vel": s[["vn_mps", "ve_mps", "vd_mps"]].to_numpy() - truth["traj_v_eb_n"][k],
        "vel_sigma": s[["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]].to_numpy(),
        "pos": np.einsum("nij,nj->ni", C_ne(lat, lon), d_e),
        "pos_sigma": s[["pn_sigma_m", "pe_sigma_m", "pd_sigma_m"]].to_numpy(),
    }


def cut_log(log: FlightLog, t_end_s: float, imu: bool = True) -> FlightLog:
    """A log's first ``t_end_s`` seconds: IMU and GNSS observations cut (``imu=False``
    withholds the IMU); no epochs table, laser or reference."""
    t0 = float(log.imu["t_gps_s"].iloc[0])
    return log.replace(
        imu=log.imu[log.imu["t_gps_s"] < t0 + t_end_s].reset_index(drop=True) if imu else None,
        gnss_obs=log.gnss_obs[log.gnss_obs["t_gps_s"] < t0 + t_end_s].reset_index(drop=True),
        gnss_epochs=None, laser=None, reference=None)


def sample_flight_cut(t_end_s: float, imu: bool = True
                      ) -> tuple[FlightLog, dict[str, np.ndarray]]:
    """The bundled sample flight's first ``t_end_s`` seconds (:func:`cut_log`), and its
    truth arrays ``traj_*`` (read by tests only)."""
    from mavpost.formats.registry import open_log
    from mavpost.sample_data import sample_data_dir

    d = sample_data_dir()
    log = open_log([d / "flight.mcap", d / "flight.obs", d / "flight.nav"])
    with np.load(d / "truth.npz") as z:
        truth = {k: z[k] for k in z.files if k.startswith("traj_")}
    return cut_log(log, t_end_s, imu), truth


def horizontal_errors(t: np.ndarray, r_e: np.ndarray, v_n: np.ndarray | None,
                      truth: Any) -> tuple[np.ndarray, np.ndarray]:
    """|horizontal| position (and velocity, NaN without ``v_n``) of a solution minus the
    truth at the truth's sample times: (N,) each, NaN at times off the truth's grid
    (e.g. 4 Hz epochs against 10 Hz truth) and where the solution is NaN.  The truth is
    the IMU point; a GNSS solution describes the antenna (the sample flight's lever arm
    is under 1 m)."""
    tt = truth["traj_t_gps_s"]
    j = np.clip(np.searchsorted(tt, t - 1e-4), 0, tt.size - 1)
    ok = np.abs(tt[j] - t) < 1e-3
    r_t = np.asarray(ecef_from_lla(truth["traj_lat_rad"][j], truth["traj_lon_rad"][j],
                                   truth["traj_h_m"][j])).reshape(-1, 3)
    d = (r_e - r_t) @ C_ne(float(truth["traj_lat_rad"][0]), float(truth["traj_lon_rad"][0])).T
    ep = np.where(ok, np.hypot(d[:, 0], d[:, 1]), np.nan)
    if v_n is None:
        return ep, np.full(t.size, np.nan)
    dv = v_n[:, :2] - truth["traj_v_eb_n"][j, :2]
    return ep, np.where(ok, np.hypot(dv[:, 0], dv[:, 1]), np.nan)
