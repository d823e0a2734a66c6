"""NovAtel ASCII logs.  No real NovAtel file is in the shared data: these files are built
from the field lists of NovAtel's documentation (INSPVA, INSPVAX, BESTPOS), with values
chosen so each conversion shows (MSL + undulation, up → down, azimuth → yaw)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.formats.novatel import crc32, read
from mavpost.formats.registry import open_log, sniff
from mavpost.geo.time import SECONDS_PER_WEEK

WEEK, SOW = 2121, 142076.5


def _record(name: str, sow: float, fields: list[object]) -> str:
    head = f"{name}A,COM1,0,73.5,FINESTEERING,{WEEK},{sow:.3f},02000040,4e77,16809"
    body = head + ";" + ",".join(str(f) for f in fields)
    return f"#{body}*{crc32(body.encode()):08x}"


def _inspvax(sow: float, az: float) -> str:
    return _record("INSPVAX", sow, [
        "INS_SOLUTION_GOOD", "INS_RTKFIXED", 51.15038975, -114.03069919, 1097.370, -17.0,
        1.5, -0.25, 0.125, 2.5, -1.25, az, 0.0176, 0.0170, 0.0349, 0.011, 0.012, 0.013,
        0.021, 0.022, 0.055, "00000000", 0])


def _bestpos(sow: float) -> str:
    return _record("BESTPOS", sow, [
        "SOL_COMPUTED", "NARROW_INT", 51.15038975, -114.03069919, 1097.370, -17.0,
        "WGS84", 0.0176, 0.0170, 0.0349, '"TSTR"', 16.5, 0.0, 39, 31, 31, 25, 0, "80",
        "35", "33"])


def test_crc_is_the_documented_block_crc() -> None:
    # CalculateBlockCRC32 of OEM7: initial 0, no final inversion — so the CRC of nothing
    # is 0, and that of one zero byte is 0 too (a zlib-style CRC gives d202ef8d)
    assert crc32(b"") == 0 and crc32(b"\x00") == 0
    assert crc32(b"\x01") == 0x77073096  # the first entry of the CRC-32 table


def test_inspvax_and_bestpos(tmp_path: Path) -> None:
    lines = [_inspvax(SOW + 0.05 * k, 350.0 + k) for k in range(20)]
    lines.insert(5, _bestpos(SOW + 0.2))
    lines.insert(9, "#RAWIMUSA,COM1,0,0.0,FINESTEERING,2121,142076.5,0,0,0;1,2,3*00000000")
    lines.insert(12, _inspvax(SOW + 0.9, 1.0).replace("1097.37", "1097.38"))  # CRC broken
    p = tmp_path / "span.txt"
    p.write_text("\r\n".join(lines) + "\r\n")
    assert sniff(p) == "novatel"
    log = read(p)
    ref = log.reference.table
    assert len(ref) == 20 and log.reference.config["source"] == "NovAtel INSPVAX"
    r0 = ref.iloc[0]
    assert r0.t_gps_s == pytest.approx(WEEK * SECONDS_PER_WEEK + SOW)
    assert r0.h_m == pytest.approx(1097.370 - 17.0)  # MSL + undulation
    assert (r0.vn_mps, r0.ve_mps, r0.vd_mps) == pytest.approx((1.5, -0.25, -0.125))
    assert np.degrees([r0.roll_rad, r0.pitch_rad]) == pytest.approx([2.5, -1.25])
    assert np.degrees(r0.yaw_rad) == pytest.approx(-10.0)  # azimuth 350° → yaw −10°
    assert np.degrees(ref["yaw_rad"].iloc[10]) == pytest.approx(0.0)
    assert r0.pd_sigma_m == pytest.approx(0.0349)
    pvt = log.receiver_pvt
    assert len(pvt) == 1 and pvt.n_sat.iloc[0] == 31 and pvt.pos_type.iloc[0] == "NARROW_INT"
    assert pvt.h_acc_m.iloc[0] == pytest.approx(np.sqrt((0.0176**2 + 0.0170**2) / 2))
    w = log.meta.extra["warnings"]
    assert len(w) == 1 and "2 records with a wrong CRC" in w[0] and "lines 10, 13" in w[0]
    assert log.meta.extra["contents"]["used"] == {"reference": "INSPVAX",
                                                  "receiver_pvt": "BESTPOS"}


def test_inspva_and_a_cut_file(tmp_path: Path) -> None:
    lines = [_record("INSPVA", SOW + k, [WEEK, SOW + k, 51.1, -114.0, 1080.37, 0.5, 0.25,
                                         -0.5, 1.0, 2.0, 181.0, "INS_SOLUTION_GOOD"])
             for k in range(5)]
    p = tmp_path / "inspva.log"
    text = "\n".join(lines) + "\n"
    p.write_text(text[:-25])  # cut inside the last record
    log = open_log([p])
    ref = log.reference.table
    assert len(ref) == 4 and ref.h_m.iloc[0] == pytest.approx(1080.37)
    assert ref.vd_mps.iloc[0] == pytest.approx(0.5)
    assert np.degrees(ref.yaw_rad.iloc[0]) == pytest.approx(-179.0)
    assert "ends inside a NovAtel record" in log.meta.extra["warnings"][0]
