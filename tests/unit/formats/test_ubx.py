"""u-blox UBX reader: real captures (walk RAWX/SFRBX/NAV-PVT, pyubx2 and RTKLIB fixtures)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.errors import FormatError
from mavpost.formats import ubx
from mavpost.geo.frames import ecef_from_lla, ned_from_ecef
from mavpost.geo.time import from_week_tow
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.ephemeris import satellite_states
from mavpost.log import LLI_HALF_CYCLE, LLI_LOSS_OF_LOCK, FlightLog
from tests.datapaths import shared_data

WALK = "gnss_imu_walk_0827/gnss_1730.ubx"


@functools.lru_cache(maxsize=1)
def _walk(path: str) -> FlightLog:
    return ubx.read(path)


@pytest.fixture(scope="module")
def walk() -> FlightLog:
    return _walk(str(shared_data(WALK)))


def test_walk_rawx_epochs_time_and_signals(walk: FlightLog) -> None:
    obs = walk.gnss_obs
    assert obs is not None and walk.gnss_epochs is not None
    t = np.unique(obs["t_gps_s"])
    assert t.size == 536 == len(walk.gnss_epochs)
    assert t[0] == pytest.approx(from_week_tow(2381, 408639.748), abs=1e-6)
    assert t[-1] == pytest.approx(from_week_tow(2381, 408773.498), abs=1e-6)
    assert np.allclose(np.diff(t), 0.25, atol=2e-3)
    per_epoch = obs.groupby("t_gps_s").size()
    assert 60 <= per_epoch.mean() <= 75
    sig = set(zip(obs["sat"].str[0], obs["signal"], strict=True))
    assert sig == {("G", "1C"), ("G", "2L"), ("G", "5Q"), ("E", "1C"), ("E", "5Q"),
                   ("E", "6B"), ("C", "6I"), ("C", "1P"), ("C", "5P"), ("S", "1C")}
    f = obs.groupby("signal")["freq_hz"].first()
    assert f["1C"] == 1575.42e6 and f["2L"] == 1227.60e6 and f["5Q"] == 1176.45e6
    assert f["6B"] == 1278.75e6 and f["6I"] == 1268.52e6
    assert obs["sat"].str.match(r"^[GECS]\d\d$").all()
    assert walk.meta.extra["leap_seconds"] == 18


def test_walk_doppler_sign_matches_pseudorange_rate(walk: FlightLog) -> None:
    # doMes > 0 for approaching satellites: −λ D is the range rate, which the
    # pseudorange rate follows (plus the common receiver clock drift).
    obs = walk.gnss_obs
    assert obs is not None
    g = obs[(obs["signal"] == "1C") & (obs["sat"].str[0] == "G")].sort_values(
        ["sat", "t_gps_s"])
    rate = g.groupby("sat")["pr_m"].diff() / g.groupby("sat")["t_gps_s"].diff()
    dop_rate = -C_MPS / g["freq_hz"] * g["dop_hz"]
    d = (rate - dop_rate).dropna()
    d = d - d.groupby(g.loc[d.index, "t_gps_s"]).transform("median")  # clock drift
    assert np.median(np.abs(d)) < 2.0  # m/s (pseudorange noise over 0.25 s)
    assert np.corrcoef(rate.dropna(), dop_rate[rate.notna()])[0, 1] > 0.99


def test_walk_validity_and_lli(walk: FlightLog) -> None:
    obs = walk.gnss_obs
    assert obs is not None
    lli = obs["lli"].to_numpy()
    assert np.isnan(obs["cp_cyc"]).any()  # cpValid = 0 rows have no phase
    assert ((lli & LLI_LOSS_OF_LOCK) != 0).sum() > 0
    assert ((lli[np.isnan(obs["cp_cyc"])] & LLI_HALF_CYCLE) == 0).all()
    # Every loss-of-lock row has a lock time below the time since the previous phase.
    o = obs[obs["cp_cyc"].notna()].sort_values(["sat", "signal", "t_gps_s"])
    g = o.groupby(["sat", "signal"])
    dt_ms = g["t_gps_s"].diff() * 1e3
    prev_lock = g["locktime_ms"].shift(1)
    lost = (o["lli"] & LLI_LOSS_OF_LOCK) != 0
    restarted = (o["locktime_ms"] < prev_lock) | (o["locktime_ms"] + 10 < dt_ms)
    assert restarted.sum() > 0
    assert not (restarted & dt_ms.notna() & ~lost).any()  # every restart is flagged


def test_lli_from_lock_time_rules() -> None:
    # One signal: continuous lock, a reset, a gap with a new lock, a half-cycle change.
    t = np.array([0.0, 0.25, 0.5, 0.75, 5.0, 5.25, 5.5])
    lock = np.array([64500, 64500, 100, 350, 2000, 2250, 2500], dtype=float)
    sub = np.array([0, 0, 0, 0, 0, 0, 1], dtype=bool)
    half = np.array([1, 1, 1, 1, 1, 0, 1], dtype=bool)
    df = pd.DataFrame({
        "t_gps_s": t, "sat": "G01", "signal": "1C", "cp_cyc": 1.0, "locktime_ms": lock,
        "sub_half": sub, "half_valid": half, "lli_rcv": 0, "legacy": False})
    lli = ubx._lli_from_lock(df)
    loss = (lli & LLI_LOSS_OF_LOCK) != 0
    assert loss.tolist() == [False, False, True, False, True, False, True]
    assert ((lli & LLI_HALF_CYCLE) != 0).tolist() == [False] * 5 + [True, False]


def test_walk_ephemeris_decoded_and_consistent_with_pseudoranges(walk: FlightLog) -> None:
    eph = walk.ephemeris
    obs = walk.gnss_obs
    pvt = walk.receiver_pvt
    assert eph is not None and obs is not None and pvt is not None
    gps = eph[eph["sat"].str[0] == "G"]
    gal = eph[(eph["sat"].str[0] == "E") & (eph["health"] == 0)]
    assert set(gps["sat"]) == {"G10", "G23", "G27", "G32"}
    assert len(gal) >= 5
    assert np.allclose(gps["sqrt_a_sqrtm"], 5153.6, atol=0.5)
    assert (gps["ecc"] < 0.03).all() and (gal["ecc"] < 0.03).all()
    assert np.allclose(gal["sqrt_a_sqrtm"], 5440.6, atol=0.5)
    assert (gps["iodc"] & 0xFF).tolist() == gps["iode"].tolist()
    t0 = float(obs["t_gps_s"].min())
    assert (np.abs(eph["t_toe_s"] - t0) < 4 * 3600).all()
    assert "gal_ai" in walk.iono  # word 5 seen; GPS page 18 not within 134 s
    # Pseudorange − geometric range + satellite clock agree across satellites (one
    # receiver clock) to within atmosphere and noise: tens of metres, not kilometres.
    p = pvt.iloc[0]
    r = np.asarray(ecef_from_lla(p["lat_rad"], p["lon_rad"], p["h_m"]))
    ep = obs[(obs["t_gps_s"] == obs["t_gps_s"].min()) & (obs["signal"] == "1C")
             & obs["sat"].str[0].isin(["G", "E"])]
    st = satellite_states(eph, ep["sat"].to_numpy(), t0, r)
    ok = st.valid
    assert ok.sum() >= 9
    rng = np.linalg.norm(st.r_e_m[ok] - r, axis=1)
    res = ep["pr_m"].to_numpy()[ok] - rng + C_MPS * st.clk_s[ok]
    res -= np.median(res)
    assert np.abs(res).max() < 30.0


def test_walk_spp_with_decoded_ephemeris_near_rtk_track(walk: FlightLog) -> None:
    from mavpost.gnss.config import GnssModelConfig
    from mavpost.gnss.spp import SppConfig, spp

    obs, eph, pvt = walk.gnss_obs, walk.ephemeris, walk.receiver_pvt
    assert obs is not None and eph is not None and pvt is not None
    cfg = SppConfig(model=GnssModelConfig(systems=("G", "E"), iono="none"))  # no GPS page 18
    first = spp(obs, eph, walk.iono, cfg)
    r0 = np.nanmedian(first.r_e_m[first.ok], axis=0)
    sol = spp(obs, eph, walk.iono, cfg, r0_e_m=r0)
    assert sol.ok.mean() > 0.95
    # receiver RTK track (NAV-PVT, cm-level when fixed) at the SPP epochs
    r_ref = np.asarray(ecef_from_lla(pvt["lat_rad"].to_numpy(), pvt["lon_rad"].to_numpy(),
                                     pvt["h_m"].to_numpy()))
    idx = np.searchsorted(pvt["t_gps_s"].to_numpy(), sol.t_gps_s - 0.01)
    e = ned_from_ecef(sol.r_e_m[sol.ok], r_ref[idx[sol.ok]])
    assert np.median(np.hypot(e[:, 0], e[:, 1])) < 12.0
    assert np.median(np.linalg.norm(e, axis=1)) < 20.0  # no ionosphere model


def test_walk_nav_pvt(walk: FlightLog) -> None:
    pvt = walk.receiver_pvt
    assert pvt is not None and len(pvt) == 536
    assert np.degrees(pvt["lat_rad"]).between(40.0960, 40.0975).all()  # a backyard
    assert np.degrees(pvt["lon_rad"]).between(-105.1480, -105.1465).all()
    assert pvt["h_m"].between(1575, 1585).all()  # ellipsoidal; hMSL is ~1601 m
    assert walk.gnss_obs is not None
    t_obs = np.unique(walk.gnss_obs["t_gps_s"])
    assert np.abs(pvt["t_gps_s"].to_numpy() - t_obs).max() < 0.005
    assert set(pvt["carr_soln"]) <= {0, 1, 2}
    assert pvt["vel_acc_mps"].between(0.053, 0.093).all()  # sAcc, mm/s → m/s
    assert pvt["vel_acc_mps"].median() == pytest.approx(0.071, abs=1e-9)


def test_pyubx2_rawx_fixture_glonass_frequencies() -> None:
    lg = ubx.read(shared_data("ubx_fixtures/pygpsdata-RXMRAWX.log"))
    obs = lg.gnss_obs
    assert obs is not None
    t = np.unique(obs["t_gps_s"])
    assert t.size == 14
    assert t[0] == pytest.approx(from_week_tow(2327, 223793.0), abs=1.0)
    assert obs.groupby("t_gps_s").size().max() == 23
    r = obs[obs["sat"].str[0] == "R"]
    k = np.round((r["freq_hz"] - 1602e6) / 0.5625e6)
    assert np.allclose(r["freq_hz"], 1602e6 + k * 0.5625e6) and k.between(-7, 6).all()
    assert set(obs["signal"]) == {"1C", "2I"}
    assert lg.ephemeris is None


def test_legacy_rxm_raw_truncated_file_reads_to_last_frame() -> None:
    lg = ubx.read(shared_data("ubx_fixtures/ubx_20080526.ubx"))
    obs, eph = lg.gnss_obs, lg.ephemeris
    assert obs is not None and eph is not None
    assert obs["t_gps_s"].nunique() == 242
    assert (obs["signal"] == "1C").all()
    warn = lg.meta.extra["warnings"]
    assert len(warn) == 1 and "byte 262126" in warn[0]
    assert eph["sat"].nunique() == 9
    assert np.allclose(eph["sqrt_a_sqrtm"], 5153.6, atol=0.5)
    assert (np.floor(eph["t_toe_s"] / 604800) == 1481).all()


def test_corrupt_frame_names_its_byte_offset(tmp_path: Path) -> None:
    data = bytearray(shared_data(WALK).read_bytes()[:200_000])
    start = data.find(b"\xb5\x62\x02\x15", 50_000)  # an RXM-RAWX frame
    data[start + 40] ^= 0xFF
    bad = tmp_path / "bad.ubx"
    bad.write_bytes(bytes(data))
    with pytest.raises(FormatError) as err:
        ubx.read(bad)
    assert err.value.where == f"byte {start}"
    assert str(bad) in str(err.value)


def test_compressed_log_reads_as_the_registry_sniffs_it(tmp_path: Path) -> None:
    import gzip

    from mavpost.formats.registry import sniff

    src = shared_data("ubx_fixtures/pygpsdata-RXMRAWX.log")
    gz = tmp_path / "rawx.ubx.gz"
    gz.write_bytes(gzip.compress(src.read_bytes()))
    assert sniff(gz) == "ubx"
    plain, packed = ubx.read(src).gnss_obs, ubx.read(gz).gnss_obs
    assert plain is not None and packed is not None
    pd.testing.assert_frame_equal(plain, packed)


def test_not_ubx(tmp_path: Path) -> None:
    p = tmp_path / "x.ubx"
    p.write_bytes(b"hello world\n" * 100)
    assert not ubx.sniff(p, p.read_bytes())
    with pytest.raises(FormatError, match="no UBX frame"):
        ubx.read(p)
    head = shared_data(WALK).read_bytes()[:4096]
    assert ubx.sniff(Path(WALK), head)


def test_sat_ids() -> None:
    assert ubx.sat_id(0, 5) == "G05" and ubx.sat_id(2, 11) == "E11"
    assert ubx.sat_id(3, 23) == "C23" and ubx.sat_id(6, 7) == "R07"
    assert ubx.sat_id(5, 2) == "J02" and ubx.sat_id(1, 123) == "S23"
    assert ubx.sat_id(6, 255) is None


def test_sensor_fusion_log_gives_the_receivers_attitude_as_reference() -> None:
    from mavpost.geo.time import gps_seconds

    log = ubx.read(shared_data("ubx_fixtures/pygpsdata-SF-calibration.log"))
    ref = log.reference
    assert ref is not None and len(ref) == 527 and ref.config["source"] == "UBX-NAV-PVAT"
    row = ref.table.iloc[0]
    # first NAV-PVAT: 2026-04-20 13:48:55 UTC (18 leap seconds), 51.2623256 N, -0.5732272 E,
    # height 82.729 m, roll 0.04165°, pitch -0.23743°, heading 168.82255°
    assert row.t_gps_s == pytest.approx(gps_seconds(2026, 4, 20, 13, 48, 55) + 18, abs=1e-3)
    assert np.degrees(row.lat_rad) == pytest.approx(51.2623256, abs=1e-9)
    assert row.h_m == pytest.approx(82.729)
    assert np.degrees([row.roll_rad, row.pitch_rad, row.yaw_rad]) == pytest.approx(
        [0.04165, -0.23743, 168.82255 - 360 * (168.82255 > 180)], abs=1e-9)
    c = log.meta.extra["contents"]
    assert c["used"] == {"reference": "NAV-PVAT"}
    assert c["not_used"]["NAV-ATT"] == "the attitude of NAV-PVAT is used"


def test_logs_without_data_channels_list_what_they_hold() -> None:  # ESF: below
    from mavpost.summary import format_summary, summarise_file

    text = format_summary(summarise_file(shared_data("ubx_fixtures/pygpsdata-RXM.log")))
    assert "not used: RXM-SFRBX (nothing usable decoded for ephemeris)" in text
    assert "RXM-MEASX 1" in text


def test_esf_meas_fixture_read_as_imu() -> None:
    """pygpsdata-ESF.log: 19 ESF-MEAS, gyro (x, y, z, temperature) and accelerometer
    messages 5 ms apart at 10 Hz from time tag 514157 ms, then three of another run."""
    log = ubx.read(shared_data("ubx_fixtures/pygpsdata-ESF.log"))
    imu = log.imu
    assert imu is not None and len(imu) == 8
    assert log.meta.extra["contents"]["used"]["imu"] == "ESF-MEAS"
    assert log.meta.extra["time_base"] == "sensor"
    t = imu["t_gps_s"].to_numpy()
    assert t[0] == pytest.approx(514.157) and t[-1] == pytest.approx(514.853)
    assert np.median(np.diff(t)) == pytest.approx(0.0995, abs=0.001)  # ~10 Hz
    # first gyro message: x 1741, y 16776932 (−284), z 16775683 (−1533) · 2⁻¹² °/s
    assert imu["gyro_x_rps"].iloc[0] == pytest.approx(np.radians(1741 / 4096))
    assert imu["gyro_y_rps"].iloc[0] == pytest.approx(np.radians(-284 / 4096))
    assert imu["gyro_z_rps"].iloc[0] == pytest.approx(np.radians(-1533 / 4096))
    assert imu["temp_degc"].iloc[0] == pytest.approx(28.25)
    # accelerometer at 514162 ms: x −693, y 576, z 10275 · 2⁻¹⁰ m/s² (clamped to t[0])
    assert imu["acc_x_mps2"].iloc[0] == pytest.approx(-693 / 1024)
    assert imu["acc_z_mps2"].iloc[0] == pytest.approx(10275 / 1024)
    g = np.linalg.norm(imu[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]].to_numpy(), axis=1)
    assert g == pytest.approx(np.full(8, 10.07), abs=0.02)  # at rest, sensor axes z up
    warn = " ".join(log.meta.extra["warnings"])
    assert "restart or jump 2 time(s)" in warn and "not GPS time" in warn


def test_esf_inspect_says_what_it_found_and_uses() -> None:
    from mavpost.summary import format_summary, summarise

    text = format_summary(summarise(ubx.read(shared_data("ubx_fixtures/pygpsdata-ESF.log"))))
    assert "found: ESF-MEAS 19" in text and "uses: imu ← ESF-MEAS" in text
    assert "times: seconds of the sensor clock" in text
