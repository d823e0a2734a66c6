"""ArduPilot raw GNSS messages (GRXH/GRXS, GRAW) in a DataFlash log.

No shared log holds them (the two erle logs have GPS/UBX1-3 only), so the logs here are
built byte by byte from ArduPilot's documented layouts (AP_GPS LogStructure: GRXH
``QdHbBB`` TimeUS,rcvTime,week,leapS,numMeas,recStat; GRXS ``QddfBBBHBBBBB``
TimeUS,prMes,cpMes,doMes,gnss,sv,freq,lock,cno,prD,cpD,doD,trk) with the real RXM-RAWX
measurements of the walk's u-blox file, and must read back as the UBX reader reads them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.formats.dataflash import read
from mavpost.formats.ubx import read as read_ubx
from mavpost.geo.time import SECONDS_PER_WEEK
from tests.datapaths import shared_data
from tests.unit.formats.sample_logs import df_header as _header
from tests.unit.formats.sample_logs import df_msg as _msg

WALK = "gnss_imu_walk_0827/gnss_1730.ubx"
N_EPOCHS = 6
def _rawx_epochs(n: int) -> tuple[list, bytes]:
    """The first ``n`` RXM-RAWX messages of the walk and their UBX frames."""
    from pyubx2 import UBXReader

    out, frames = [], b""
    with shared_data(WALK).open("rb") as f:
        for raw, msg in UBXReader(f, protfilter=2):
            if msg is not None and msg.identity == "RXM-RAWX":
                out.append(msg)
                frames += raw
                if len(out) == n:
                    break
    return out, frames


def _rawx_log(epochs: list, drop_last: int = 0) -> bytes:
    data = _header()
    for k, m in enumerate(epochs):
        t_us = 10_000_000 + 250_000 * k
        g = getattr
        meas = [i for i in range(1, m.numMeas + 1) if g(m, f"sigId_{i:02d}") == 0]
        data += _msg(130, t_us + 30_000, 3, round(m.rcvTow * 1000), m.week, 20, 80,
                     400964000, -1051474000, 158000, 0.0, 0.0, 0.0)
        data += _msg(200, t_us, m.rcvTow, m.week, m.leapS, len(meas), 1)
        for i in meas[:len(meas) - (drop_last if k == len(epochs) - 1 else 0)]:
            s = f"_{i:02d}"
            trk = (g(m, "prValid" + s) | g(m, "cpValid" + s) << 1 | g(m, "halfCyc" + s) << 2
                   | g(m, "subHalfCyc" + s) << 3)
            data += _msg(201, t_us, g(m, "prMes" + s), g(m, "cpMes" + s), g(m, "doMes" + s),
                         g(m, "gnssId" + s), g(m, "svId" + s), g(m, "freqId" + s),
                         g(m, "locktime" + s), g(m, "cno" + s), g(m, "prStd" + s),
                         g(m, "cpStd" + s), g(m, "doStd" + s), trk)
    return data


@pytest.fixture(scope="module")
def walk_start(tmp_path_factory: pytest.TempPathFactory) -> tuple[list, pd.DataFrame]:
    """The walk's first RAWX messages and the UBX reader's table of the same frames."""
    msgs, frames = _rawx_epochs(N_EPOCHS)
    path = tmp_path_factory.mktemp("ubx") / "walk_start.ubx"
    path.write_bytes(frames)
    return msgs, read_ubx(path).gnss_obs


@pytest.fixture(scope="module")
def epochs(walk_start: tuple[list, pd.DataFrame]) -> list:
    return walk_start[0]


def test_grxh_grxs_read_as_the_ubx_reader_reads_rawx(
        tmp_path: Path, walk_start: tuple[list, pd.DataFrame]) -> None:
    epochs, ubx_obs = walk_start
    path = tmp_path / "raw.bin"
    path.write_bytes(_rawx_log(epochs))
    log = read(path)
    assert log.meta.extra["contents"]["used"]["gnss_obs"] == "GRXH + GRXS"
    obs, ep = log.gnss_obs, log.gnss_epochs
    assert obs is not None and ep is not None and len(ep) == N_EPOCHS
    t0 = epochs[0].week * SECONDS_PER_WEEK + epochs[0].rcvTow
    assert ep["t_gps_s"].iloc[0] == pytest.approx(t0, abs=1e-9)
    # the same measurements as the UBX file's single-band signals of those epochs
    ref = ubx_obs[ubx_obs["t_gps_s"] <= ep["t_gps_s"].iloc[-1] + 1e-6]
    ref = ref[ref["signal"].isin({"1C", "2I"})]
    key = ["t_gps_s", "sat", "signal"]
    a = obs.sort_values(key).reset_index(drop=True)
    b = ref.sort_values(key).reset_index(drop=True)
    assert len(a) == len(b) == 96  # 16 single-band measurements an epoch
    assert (a["sat"] == b["sat"]).all() and (a["signal"] == b["signal"]).all()
    for col in ("t_gps_s", "pr_m", "cp_cyc", "dop_hz", "cn0_dbhz", "freq_hz", "pr_std_m",
                "cp_std_cyc", "dop_std_hz", "locktime_ms"):
        np.testing.assert_allclose(a[col], b[col], rtol=0, atol=1e-3 if col == "dop_hz" else 0,
                                   equal_nan=True, err_msg=col)  # doMes is a float32 in GRXS
    np.testing.assert_array_equal(a["lli"], b["lli"])
    assert set(a["sat"].str[0]) == {"G", "E", "S"}  # what the walk's receiver tracked


def test_grxs_fewer_than_announced_and_before_any_header(tmp_path: Path,
                                                         epochs: list) -> None:
    data = _rawx_log(epochs[:2], drop_last=3)
    head = _header()
    stray = data[len(head):]  # GPS + GRXH + GRXS ... : put one GRXS before any GRXH
    first_grxs = stray.index(b"\xa3\x95" + bytes([201]))
    grxs = stray[first_grxs:first_grxs + 41]
    path = tmp_path / "short.bin"
    path.write_bytes(head + grxs + stray)
    log = read(path)
    warn = " ".join(log.meta.extra["warnings"])
    assert "1 GRXS measurement(s) before the first GRXH" in warn
    assert "1 GRXH epoch(s) are not followed by the number of GRXS" in warn
    assert log.gnss_epochs is not None and len(log.gnss_epochs) == 2


def test_grxs_glonass_channel_and_two_bands(tmp_path: Path) -> None:
    data = _header() + _msg(200, 1_000_000, 100.5, 2381, 18, 4, 1)
    for gnss, sv, freq_id in ((6, 3, 8), (6, 4, 0), (0, 7, 0), (0, 7, 0)):  # G07 twice
        data += _msg(201, 1_000_000, 2.2e7, 1.1e8, 900.0, gnss, sv, freq_id, 5000, 41,
                     3, 2, 4, 0b0111)
    path = tmp_path / "glo.bin"
    path.write_bytes(data)
    log = read(path)
    obs = log.gnss_obs.set_index("sat")
    assert list(obs.index) == ["R03", "R04"]  # G07 logged twice: bands unknown, left out
    assert obs.loc["R03", "freq_hz"] == pytest.approx(1602e6 + 0.5625e6)  # k = +1
    assert obs.loc["R04", "freq_hz"] == pytest.approx(1602e6 - 7 * 0.5625e6)  # k = -7
    assert obs.loc["R03", "pr_std_m"] == pytest.approx(0.08)  # 0.01 · 2³
    assert obs.loc["R03", "cp_std_cyc"] == pytest.approx(0.008)
    assert obs.loc["R03", "dop_std_hz"] == pytest.approx(0.032)
    assert log.gnss_epochs["t_gps_s"].iloc[0] == pytest.approx(2381 * SECONDS_PER_WEEK + 100.5)
    assert any("logged more than once in an epoch" in w for w in log.meta.extra["warnings"])


def test_graw_legacy_rows(tmp_path: Path) -> None:
    data = _header()
    week, ms = 2381, 320_000_000
    for k in range(3):
        for sv, qi in ((5, 7), (12, 4), (133, 7)):
            data += _msg(202, 5_000_000 + k * 200_000, ms + 200 * k, week, 3, sv,
                         1.0e8 + k + sv, 2.1e7 + sv, -1500.5 + sv, qi, 40 + k, 0)
    path = tmp_path / "graw.bin"
    path.write_bytes(data)
    log = read(path)
    obs = log.gnss_obs
    assert obs is not None and len(obs) == 9
    assert log.meta.extra["contents"]["used"]["gnss_obs"] == "GRAW"
    assert sorted(set(obs["sat"])) == ["G05", "G12", "S33"]
    g12 = obs[obs["sat"] == "G12"]
    assert g12["cp_cyc"].isna().all() and g12["pr_m"].notna().all()  # mesQI 4: no phase
    first = obs[(obs["sat"] == "G05")].iloc[0]
    assert first["t_gps_s"] == pytest.approx(week * SECONDS_PER_WEEK + 320000.0)
    assert first["pr_m"] == pytest.approx(2.1e7 + 5) and first["dop_hz"] == pytest.approx(-1495.5)
    assert len(log.gnss_epochs) == 3
