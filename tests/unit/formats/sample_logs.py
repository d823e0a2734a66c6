"""Synthetic flight logs holding every channel, for the format and summary tests."""

from __future__ import annotations

import struct

import numpy as np
import pandas as pd

from mavpost.log import (
    AIRSPEED,
    BARO,
    EPHEMERIS,
    EPOCHS,
    GLONASS_EPHEMERIS,
    GNSS_OBS,
    IMU,
    NAV_SOLUTION,
    RECEIVER_PVT,
    FlightLog,
    LaserScans,
    Metadata,
    NavSolution,
    Schema,
)

T0 = 1398729600.0  # 2024-05-03 00:00:00 GPST


def random_table(schema: Schema, t: np.ndarray, rng: np.random.Generator,
                 nan_fraction: float = 0.1) -> pd.DataFrame:
    """A table of ``schema`` with every column, random values, some NaN in float columns."""
    n = len(t)
    data: dict[str, np.ndarray] = {}
    for c in schema.columns:
        kind = np.dtype(c.dtype).kind
        if c.name in ("t_gps_s", "t_toc_s"):
            data[c.name] = t
        elif kind == "f":
            v = rng.normal(scale=1e3, size=n)
            v[rng.random(n) < nan_fraction] = np.nan
            data[c.name] = v
        elif kind in "iu":
            data[c.name] = rng.integers(0, 200, size=n)
        else:
            data[c.name] = rng.choice(["G05", "E11", "C21", "R07"], size=n)
    return schema.make(data)


def gnss_obs(t_epochs: np.ndarray, rng: np.random.Generator) -> pd.DataFrame:
    """Long-form observations: per epoch 3-5 satellites of G/E/R with 1-2 signals each."""
    rows: dict[str, list] = {k: [] for k in GNSS_OBS.names}
    sats = {"G": ["G05", "G07", "G13"], "E": ["E11", "E12"], "R": ["R07"]}
    sigs = {"G": ["1C", "2W"], "E": ["1C", "5Q"], "R": ["1C"]}
    for t in t_epochs:
        for sysl, ss in sats.items():
            for s in ss:
                if rng.random() < 0.2:
                    continue
                for sig in sigs[sysl]:
                    rows["t_gps_s"].append(t)
                    rows["sat"].append(s)
                    rows["signal"].append(sig)
                    rows["pr_m"].append(2.2e7 + rng.normal() * 1e6)
                    rows["cp_cyc"].append(np.nan if rng.random() < 0.1 else 1.1e8 + rng.normal())
                    rows["dop_hz"].append(rng.normal() * 1e3)
                    rows["cn0_dbhz"].append(40 + rng.normal())
                    rows["lli"].append(int(rng.random() < 0.05))
                    rows["ssi"].append(int(rng.integers(0, 9)))
                    rows["freq_hz"].append(1575.42e6)
    return GNSS_OBS.make({k: np.asarray(v) for k, v in rows.items()})


def solution(t: np.ndarray, rng: np.random.Generator, name: str) -> NavSolution:
    """A NavSolution with every column plus two estimated-state columns."""
    df = random_table(NAV_SOLUTION, t, rng, nan_fraction=0.0)
    df["lat_rad"] = np.radians(78.93 + 1e-4 * rng.normal(size=len(t)))
    df["lon_rad"] = np.radians(11.86 + 1e-4 * rng.normal(size=len(t)))
    df["pn_sigma_m"] = np.abs(df["pn_sigma_m"]) / 1e3
    df["bg_x_rps"] = rng.normal(size=len(t)) * 1e-4
    df["clk_m"] = rng.normal(size=len(t)) * 10
    return NavSolution(df, name=name, config={"filter": name, "q": [1e-3, 2.5], "n": 3})


def full_log(rng: np.random.Generator, n_imu: int = 2000, n_scans: int = 200
             ) -> tuple[FlightLog, dict[str, NavSolution]]:
    """A FlightLog with every channel (NaNs, gaps, saturation, temperatures, extras)
    and two further solutions."""
    t_imu = T0 + np.arange(n_imu) * 0.01
    t_imu = np.delete(t_imu, np.s_[500:560])  # a 0.61 s gap
    n = len(t_imu)
    imu = random_table(IMU, t_imu, rng, nan_fraction=0.0)
    imu["temp_degc"] = np.where(rng.random(n) < 0.3, np.nan, 25 + rng.normal(size=n))
    imu["sat_flags"] = np.where(rng.random(n) < 0.02, 9, 0).astype(np.uint8)
    imu["counter"] = np.arange(n, dtype=np.int64)  # an extra column
    t_epochs = T0 + np.arange(0, 20, 1.0)
    obs = gnss_obs(t_epochs, rng)
    epochs = random_table(EPOCHS, t_epochs, rng)
    eph = random_table(EPHEMERIS, T0 + np.arange(6) * 7200.0, rng)
    geph = random_table(GLONASS_EPHEMERIS, T0 + np.arange(3) * 1800.0, rng)
    t5 = T0 + np.arange(100) * 0.2
    pvt = random_table(RECEIVER_PVT, t5, rng)
    baro = random_table(BARO, t5, rng).drop(columns=["alt_m"])  # optional column absent
    air = random_table(AIRSPEED, t5, rng)
    scans = rng.uniform(0.1, 30.0, size=(n_scans, 91)).astype(np.float32).astype(np.float64)
    scans[rng.random(scans.shape) < 0.15] = np.nan
    t_scan = T0 + np.arange(n_scans) * 0.1
    laser = LaserScans(t_scan, np.radians(np.linspace(-90.0, 90.0, 91)), scans, 30.0, 0.02,
                       poses=rng.normal(size=(n_scans, 3)))
    meta = Metadata(
        lever_arm_ba_b_m=(0.1, -0.02, -0.3),
        C_br=((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
        lever_arm_bl_b_m=(0.2, 0.0, 0.05),
        C_bl=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        approx_r_e_m=(1202434.1303, 252632.2212, 6237772.4351),
        marker="NYA1", receiver="TRIMBLE NETR9",
        sensor_specs={"gyro_noise_rps_rthz": 1e-4, "acc_noise_mps2_rthz": 2e-3},
        sources=("sim://flight", "truth.csv"),
        extra={"note": "synthetic", "obs_types": {"G": ["C1C", "L1C"]}},
    )
    ref = solution(t5, rng, "truth")
    log = FlightLog(imu=imu, gnss_obs=obs, gnss_epochs=epochs, ephemeris=eph,
                    glonass_ephemeris=geph, iono={"gps_alpha": (1e-8, 2e-8, -1e-7, 0.0)},
                    receiver_pvt=pvt, laser=laser, baro=baro, airspeed=air, reference=ref,
                    meta=meta)
    sols = {"eskf20": solution(t5, rng, "eskf20"), "spp": solution(t5[::5], rng, "spp")}
    return log, sols


# --- DataFlash logs built byte by byte ------------------------------------------------------

DF_FORMATS = {  # type id: (name, struct format, columns), ArduPilot's documented layouts
    128: ("FMT", "BBnNZ", "Type,Length,Name,Format,Columns"),
    130: ("GPS", "QBIHBCLLefff", "TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ"),
    200: ("GRXH", "QdHbBB", "TimeUS,rcvTime,week,leapS,numMeas,recStat"),
    201: ("GRXS", "QddfBBBHBBBBB",
          "TimeUS,prMes,cpMes,doMes,gnss,sv,freq,lock,cno,prD,cpD,doD,trk"),
    202: ("GRAW", "QIHBBddfBbB", "TimeUS,WkMS,Week,numSV,sv,cpMes,prMes,doMes,mesQI,cno,lli"),
}
_DF_PY = {"n": "4s", "N": "16s", "Z": "64s", "L": "i", "e": "i", "C": "H"}


def df_struct(fmt: str) -> struct.Struct:
    """The little-endian struct of a DataFlash format string."""
    return struct.Struct("<" + "".join(_DF_PY.get(c, c) for c in fmt))


def df_msg(mid: int, *values: object) -> bytes:
    """One DataFlash message of type ``mid`` (:data:`DF_FORMATS`)."""
    return b"\xa3\x95" + bytes([mid]) + df_struct(DF_FORMATS[mid][1]).pack(*values)


def df_header() -> bytes:
    """The FMT records of every type in :data:`DF_FORMATS`."""
    out = b""
    for mid, (name, fmt, cols) in DF_FORMATS.items():
        out += df_msg(128, mid, 3 + df_struct(fmt).size, name.encode(), fmt.encode(),
                      cols.encode())
    return out


def df_raw_gnss_log(n_epochs: int = 4) -> bytes:
    """A small DataFlash log with GPS fixes and GRXH/GRXS raw epochs (made-up values)."""
    data = df_header()
    for k in range(n_epochs):
        t_us, tow = 10_000_000 + 200_000 * k, 300000.0 + 0.2 * k
        data += df_msg(130, t_us + 20_000, 3, round(tow * 1000), 2381, 9, 90, 400964000,
                       -1051474000, 158000, 1.0, 90.0, 0.0)
        sats = ((0, 5, 0), (0, 12, 0), (2, 11, 0), (6, 3, 8))
        data += df_msg(200, t_us, tow, 2381, 18, len(sats), 1)
        for j, (gnss, sv, freq) in enumerate(sats):
            data += df_msg(201, t_us, 2.1e7 + 1e5 * j + 150.0 * k, 1.1e8 + 800.0 * k,
                           -800.0 + j, gnss, sv, freq, 2000 + 200 * k, 40 + j, 4, 3, 5, 15)
    return data
