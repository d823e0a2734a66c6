"""The walk data set's IMU against its own GNSS: the mounting, units and timing of
``examples/walk_0827_imu.toml`` checked from the data (gravity at rest, the yaw rate
against the RTK track's course rate), and the loose filter on the walk (the IMU aided
by mavpost's SPP and carrier-phase velocity) against the RTK-fixed epochs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.formats.imu_csv import load_mapping
from mavpost.formats.registry import open_log
from mavpost.fusion.config import load_config
from mavpost.fusion.loose import run_loose
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.log import FlightLog
from tests.datapaths import shared_data

ROOT = Path(__file__).resolve().parents[2]
MAPPING = ROOT / "examples" / "walk_0827_imu.toml"
PROFILE = ROOT / "examples" / "mems_icm20948.toml"
G_LOCAL = 9.796  # normal gravity at 40.1° N, 1600 m


@pytest.fixture(scope="module")
def walk() -> Path:
    return shared_data("gnss_imu_walk_0827")


def _track(ref_tab: object) -> tuple[np.ndarray, np.ndarray]:
    t = ref_tab["t_gps_s"].to_numpy()  # type: ignore[index]
    r = np.asarray(ecef_from_lla(ref_tab["lat_rad"].to_numpy(),  # type: ignore[index]
                                 ref_tab["lon_rad"].to_numpy(),  # type: ignore[index]
                                 ref_tab["h_m"].to_numpy())).reshape(-1, 3)  # type: ignore[index]
    C = C_ne(float(ref_tab["lat_rad"].iloc[0]), float(ref_tab["lon_rad"].iloc[0]))  # type: ignore[index]
    return t, (r - r[0]) @ C.T


def test_walk_imu_agrees_with_its_rtk_track(walk: Path) -> None:
    """At rest the specific force is on body −z (z down) with |f| ≈ g (g units right);
    while walking the body-z rate follows the RTK course rate with the right sign and
    scale (°/s units right, z not mirrored).  A mirrored or swapped mapping, or rad/s
    read as °/s, fails one of these."""
    imu = open_log([walk / "imu_1730.csv"],
                   {"imu_csv": {"mapping": load_mapping(MAPPING)}}).imu
    ref = open_log([walk / "gnss_1730_sf.pos"]).reference
    assert imu is not None and ref is not None
    t = imu["t_gps_s"].to_numpy()
    tr, p = _track(ref.table)
    f = imu[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]].to_numpy()
    rest = t < tr[0] + 11.0  # the walker starts at 12 s
    fm = f[rest].mean(axis=0)
    assert fm[2] < 0 and abs(np.linalg.norm(fm) / G_LOCAL - 1.0) < 0.03
    assert np.hypot(fm[0], fm[1]) < 0.05 * G_LOCAL
    # course rate from the RTK positions (central differences) while walking
    v = np.gradient(p, tr, axis=0)
    speed = np.hypot(v[:, 0], v[:, 1])
    course_rate = np.gradient(np.unwrap(np.arctan2(v[:, 1], v[:, 0])), tr)
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (imu["gyro_z_rps"].to_numpy()[1:]
                                                  + imu["gyro_z_rps"].to_numpy()[:-1])
                                           * np.diff(t))])
    tg = np.arange(tr[60], tr[-60], 0.01)
    walking = np.interp(tg, tr, speed) > 0.8
    c = np.interp(tg, tr, course_rate)[walking]
    best = max(np.corrcoef(c, np.gradient(np.interp(tg + lag, t, yaw), tg)[walking])[0, 1]
               for lag in np.arange(0.0, 0.61, 0.05))
    slope = np.polyfit(c, np.gradient(np.interp(tg + 0.4, t, yaw), tg)[walking], 1)[0]
    # the walker's heading leads the path by a few tenths of a second
    assert best > 0.85 and 0.8 < slope < 1.2


@pytest.fixture(scope="module")
def walk_log(walk: Path) -> FlightLog:
    return open_log([walk / "gnss_1730.ubx", walk / "imu_1730.csv"],
                    {"imu_csv": {"mapping": load_mapping(MAPPING)}})


def test_loose_on_the_walk_against_the_rtk_fixed_epochs(walk: Path, walk_log: FlightLog
                                                        ) -> None:
    """The loose filter on the walk aided by mavpost's SPP and carrier-phase interval
    velocities: at rest its velocity holds (a hand's motion in the gyro-bias σ), it
    finds the heading while walking and does not run off behind its own gate: every
    RTK-fixed epoch within 12 m (SPP's own error here is 8–9 m: the code's), the
    mean velocity over ±0.25 s after the heading settles within 0.3 m/s RMS of the
    RTK positions' central difference."""
    ref = open_log([walk / "gnss_1730_sf.pos"]).reference
    assert ref is not None
    res = run_loose(walk_log, load_config("loose", None, PROFILE), aiding="spp")
    tab = res.solution.table
    tr, p = _track(ref.table)
    fixed = ref.table["rtklib_q"].to_numpy() == 1
    t = tab["t_gps_s"].to_numpy()
    t0 = tr[0]
    j = np.clip(np.searchsorted(t, tr), 1, t.size - 1)
    near = np.abs(t[j] - tr) < 0.02
    r_s = np.asarray(ecef_from_lla(tab["lat_rad"].to_numpy()[j], tab["lon_rad"].to_numpy()[j],
                                   tab["h_m"].to_numpy()[j])).reshape(-1, 3)
    r_r = np.asarray(ecef_from_lla(ref.table["lat_rad"].to_numpy(),
                                   ref.table["lon_rad"].to_numpy(),
                                   ref.table["h_m"].to_numpy())).reshape(-1, 3)
    C = C_ne(float(ref.table["lat_rad"].iloc[0]), float(ref.table["lon_rad"].iloc[0]))
    dn = (r_s - r_r) @ C.T
    d = np.hypot(dn[:, 0], dn[:, 1])
    sel = fixed & near & np.isfinite(d)
    assert sel.sum() > 330 and np.max(d[sel]) < 12.0
    assert res.config["t_heading_valid_gps_s"] - t0 < 30.0
    vc = np.full_like(p, np.nan)
    vc[1:-1] = (p[2:] - p[:-2]) / (tr[2:] - tr[:-2])[:, None]
    v = tab[["vn_mps", "ve_mps"]].to_numpy()
    err = []
    for k in np.flatnonzero(fixed):
        w = (t >= tr[k] - 0.25) & (t <= tr[k] + 0.25)
        if w.sum() > 3 and np.all(np.isfinite(v[w])) and np.all(np.isfinite(vc[k])):
            vm = np.trapezoid(v[w], t[w], axis=0) / (t[w][-1] - t[w][0])
            err.append((tr[k] - t0, np.hypot(*(vm - vc[k, :2]))))
    e = np.array(err)
    rest, settled = e[:, 0] < 11.0, e[:, 0] > 45.0
    assert np.sqrt(np.mean(e[rest, 1] ** 2)) < 0.05
    assert np.sqrt(np.mean(e[settled, 1] ** 2)) < 0.3
