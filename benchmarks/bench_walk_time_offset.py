"""The walk's IMU-to-GNSS time offset and axis mapping, measured from the data itself.

The IMU CSV of gnss_imu_walk_0827 is timed by RTKLIB time tags: the arrival of each
line at the logging PC.  The reader fits the sample clock to the earliest arrivals; the
smallest transport delay (and the sensor's own filter delay) stays in the times.  Two
measurements of what is left, both with the mapping of ``examples/walk_0827_imu.toml``
but its ``time_offset_s`` set to 0:

1. **Accelerometer against the RTK track** (no filter): the horizontal specific force,
   turned to north/east by the integrated gyro yaw (bias from the rest at the start)
   and a free heading and accelerometer offset per 20 s segment, is fitted to the RTK
   positions' second difference (both low-passed at 0.7 Hz); the RMS misfit against a
   shift δ of the IMU times.  The same fit tells the mounting: a mirrored x/y (the
   complex conjugate) fits far worse.
2. **Loose filter** (aided by mavpost's SPP and carrier-phase interval velocities): the
   RMS of the horizontal velocity innovations and their normalised mean square (NIS)
   after 45 s, against δ.

Also the checks of the mounting (gravity on body +z down at rest; the body-z gyro rate
against the RTK course rate) that ``tests/integration/test_walk_imu.py`` asserts.

Usage (from the repository root; the shared data folder must exist)::

    python benchmarks/bench_walk_time_offset.py [--write]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, write_section  # noqa: E402
from benchmarks.bench_walk import MAPPING, PROFILE, WALK  # noqa: E402
from mavpost.formats.imu_csv import load_mapping  # noqa: E402
from mavpost.formats.registry import open_log  # noqa: E402
from mavpost.geo.frames import C_ne, ecef_from_lla  # noqa: E402


def accel_fit_misfit(imu: object, ref: object, shifts: np.ndarray, conj: bool = False
                     ) -> np.ndarray:
    """(S,) RMS misfit m/s² of the horizontal specific force against the RTK
    acceleration for each IMU time shift (module docstring, item 1)."""
    t = imu["t_gps_s"].to_numpy()  # type: ignore[index]
    f = imu[["acc_x_mps2", "acc_y_mps2"]].to_numpy()  # type: ignore[index]
    wz = imu["gyro_z_rps"].to_numpy()  # type: ignore[index]
    tr = ref["t_gps_s"].to_numpy()  # type: ignore[index]
    r = np.asarray(ecef_from_lla(ref["lat_rad"].to_numpy(), ref["lon_rad"].to_numpy(),  # type: ignore[index]
                                 ref["h_m"].to_numpy())).reshape(-1, 3)  # type: ignore[index]
    C = C_ne(float(ref["lat_rad"].iloc[0]), float(ref["lon_rad"].iloc[0]))  # type: ignore[index]
    p = (r - r[0]) @ C.T
    b, a = butter(2, 0.7 / 2.0)
    an = np.gradient(np.gradient(filtfilt(b, a, p[:, :2], axis=0), tr, axis=0), tr, axis=0)
    rest = t < tr[0] + 11.0
    tg = np.arange(t[0] + 1.0, t[-1] - 1.0, 0.01)
    fi = np.column_stack([np.interp(tg, t, f[:, k]) for k in range(2)])
    bb, aa = butter(2, 0.7 / 50.0)
    fl = filtfilt(bb, aa, fi, axis=0)
    psi = np.cumsum(np.interp(tg, t, wz - wz[rest].mean())) * 0.01
    ta = np.arange(tr[0] + 13.0, tr[-1] - 20.0, 0.05)
    A = np.interp(ta, tr, an[:, 0]) + 1j * np.interp(ta, tr, an[:, 1])
    out = np.empty(shifts.size)
    for i, d in enumerate(shifts):
        u = np.interp(ta + d, tg, fl[:, 0]) + 1j * np.interp(ta + d, tg, fl[:, 1])
        if conj:
            u = np.conj(u)
        rot = np.exp(1j * np.interp(ta + d, tg, psi))
        res = []
        for s in range(0, ta.size, 400):  # 20 s segments: free heading and offset
            sl = slice(s, s + 400)
            M = np.column_stack([rot[sl] * u[sl], rot[sl]])
            x, *_ = np.linalg.lstsq(M, A[sl], rcond=None)
            res.append(A[sl] - M @ x)
        out[i] = float(np.sqrt(np.mean(np.abs(np.concatenate(res)) ** 2)))
    return out


def parabola_min(x: np.ndarray, y: np.ndarray) -> float:
    """x of the minimum of a parabola through the smallest y and its two neighbours."""
    k = int(np.clip(np.argmin(y), 1, y.size - 2))
    c = np.polyfit(x[k - 1:k + 2], y[k - 1:k + 2], 2)
    return float(-c[1] / (2 * c[0])) if c[0] > 0 else float(x[k])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    mapping = dataclasses.replace(load_mapping(MAPPING), time_offset_s=0.0)
    log = open_log([WALK / "gnss_1730.ubx", WALK / "imu_1730.csv"],
                   {"imu_csv": {"mapping": mapping}})
    ref = open_log([WALK / "gnss_1730_sf.pos"]).reference
    assert ref is not None and log.imu is not None
    tab = ref.table
    imu = log.imu
    rest = imu["t_gps_s"].to_numpy() < float(tab["t_gps_s"].iloc[0]) + 11.0
    f_rest = imu[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]].to_numpy()[rest].mean(axis=0)
    shifts = np.round(np.arange(-0.20, 0.201, 0.01), 3)
    mis = accel_fit_misfit(imu, tab, shifts)
    mis_conj = accel_fit_misfit(imu, tab, shifts, conj=True)
    d_acc = parabola_min(shifts, mis)
    print(f"gravity at rest, body: {np.round(f_rest, 3)} m/s² (|f| {np.linalg.norm(f_rest):.3f})")
    print(f"accelerometer fit: misfit {mis.min():.3f} m/s² at {shifts[np.argmin(mis)]:+.2f} s "
          f"(parabola {d_acc:+.3f} s); mirrored x/y {mis_conj.min():.3f} m/s²", flush=True)

    from mavpost.fusion.config import load_config
    from mavpost.fusion.loose import receiver_fixes, run_loose

    cfg = load_config("loose", None, PROFILE)
    fx = receiver_fixes(log, cfg, "spp")
    t0 = float(tab["t_gps_s"].iloc[0])
    rows = []
    for d in (-0.10, -0.08, -0.06, -0.05, -0.045, -0.04, -0.03, -0.02, 0.0, 0.03):
        im = imu.copy()
        im["t_gps_s"] = im["t_gps_s"] + d
        lg = log.replace(imu=im)
        import mavpost.fusion.loose as loose_mod

        keep = loose_mod.receiver_fixes
        loose_mod.receiver_fixes = lambda *a, **k: fx  # the same aiding for every shift
        try:
            res = run_loose(lg, cfg, aiding="spp")
        finally:
            loose_mod.receiver_fixes = keep
        m = res.measurements
        v = m[(m["kind"] == "vel") & (m["sat"] != "d") & (m["t_gps_s"] - t0 > 45.0)]
        nu = v["innovation"].to_numpy()
        s = v["innovation_var"].to_numpy()
        rows.append((d, float(np.sqrt(np.nanmean(nu ** 2))), float(np.nanmean(nu ** 2 / s)),
                     int(res.config["relocks"])))
        print(f"loose, IMU times {d:+.3f} s: velocity innovations RMS {rows[-1][1]:.3f} m/s, "
              f"NIS {rows[-1][2]:.2f}, relocks {rows[-1][3]}", flush=True)
    lines = [
        "<!-- walk-time-offset:start -->",
        "## Walk: the IMU's time offset and mounting from the data "
        "(`benchmarks/bench_walk_time_offset.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_walk_time_offset.py --write`.  The IMU CSV is timed "
        "by the arrival of its lines (RTKLIB time tags, lower envelope): the smallest "
        "transport delay stays in the times.  Mapping `examples/walk_0827_imu.toml` with its "
        "`time_offset_s` set to 0; δ is added to the IMU times.",
        "",
        f"- Gravity at rest in body axes: {np.round(f_rest, 3).tolist()} m/s² (|f| "
        f"{np.linalg.norm(f_rest):.3f}: on +z down, a 1.5 % scale/bias the filter estimates).",
        f"- Accelerometer against the RTK track's acceleration (no filter, 20 s segments): "
        f"least misfit {mis.min():.3f} m/s² at δ = {shifts[np.argmin(mis)]:+.2f} s "
        f"(parabola {d_acc:+.3f} s); at δ = 0 {mis[np.argmin(np.abs(shifts))]:.3f}; with x/y "
        f"mirrored at best {mis_conj.min():.3f} m/s² (the mapping's handedness is right).",
        "",
        "| δ s | loose velocity innovations RMS m/s (after 45 s) | NIS | relocks |",
        "|---|---|---|---|",
    ]
    lines += [f"| {d:+.3f} | {a:.3f} | {b:.2f} | {c} |" for d, a, b, c in rows]
    lines.append("")
    lines.append("Both place the IMU's samples about 30–60 ms before their arrival times; the "
                 "mapping carries `time_offset_s = -0.045`.")
    lines.append("<!-- walk-time-offset:end -->")
    if args.write:
        write_section("<!-- walk-time-offset:start -->", "<!-- walk-time-offset:end -->",
                      "\n".join(lines))


if __name__ == "__main__":
    main()
