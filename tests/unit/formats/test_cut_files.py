"""Files cut off by a power loss or a stopped copy: read up to the last complete record,
with a warning naming where they stop (gzip streams, Compact RINEX in gzip, RINEX
navigation, RTKLIB .pos, solution CSV)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.errors import FormatError
from mavpost.formats.registry import open_file
from mavpost.geo.time import gps_seconds
from tests.datapaths import shared_data

ROOT = Path(__file__).resolve().parents[3]


def _cut(tmp_path: Path, src: Path, n: int, name: str) -> Path:
    out = tmp_path / name
    out.write_bytes(src.read_bytes()[:n])
    return out


def test_cut_gzip_rinex_nav(tmp_path: Path) -> None:
    src = shared_data("igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz")
    full = open_file(src).log.ephemeris
    cut = open_file(_cut(tmp_path, src, src.stat().st_size // 2, "GN_cut.rnx.gz")).log
    warn = cut.meta.extra["warnings"]
    assert len(warn) == 2
    assert "gzip stream ends early at compressed byte 16197" in warn[0]
    assert "ends inside the record of G23 that starts at line 824" in warn[1]
    eph = cut.ephemeris
    assert len(eph) == 102 < len(full)
    pd.testing.assert_frame_equal(eph, full.iloc[:102].reset_index(drop=True))


def test_cut_gzip_compact_rinex_obs(tmp_path: Path) -> None:
    src = shared_data("epn_esbc_2020177/ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz")
    log = open_file(_cut(tmp_path, src, 200_000, "ESBC_cut.crx.gz")).log
    assert "gzip stream ends early at compressed byte 200000" in log.meta.extra["warnings"][0]
    ep = log.gnss_epochs
    # the whole epochs before the cut: 00:00:00 to 01:09:30 GPST at 30 s (same values as
    # the uncut file's first 140 epochs, checked when this test was written)
    assert len(ep) == 140 and len(log.gnss_obs) == 20763
    assert ep["t_gps_s"].iloc[0] == gps_seconds(2020, 6, 25, 0, 0, 0.0)
    assert ep["t_gps_s"].iloc[-1] == gps_seconds(2020, 6, 25, 1, 9, 30.0)
    assert set(np.diff(ep["t_gps_s"])) == {30.0}


def test_truncated_gzip_with_nothing_inside_is_an_error(tmp_path: Path) -> None:
    src = shared_data("igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz")
    with pytest.raises(FormatError, match=r"GN_head\.rnx\.gz"):  # nothing to read: refused
        open_file(_cut(tmp_path, src, 12, "GN_head.rnx.gz"), format="rinex")


def test_cut_plain_rinex_nav_mid_record(tmp_path: Path) -> None:
    src = shared_data("rtklib_geonet_0759_3040/07590920.05n")
    full = open_file(src).log.ephemeris
    data = src.read_bytes()
    log = open_file(_cut(tmp_path, src, len(data) // 2 + 7, "cut.05n")).log
    assert any("record of G18 that starts at line 653" in w for w in log.meta.extra["warnings"])
    assert len(log.ephemeris) == 80
    pd.testing.assert_frame_equal(log.ephemeris, full.iloc[:80].reset_index(drop=True))
    # cut right after a line end inside a record: too few lines, same result
    lines = data.splitlines(keepends=True)
    whole = _cut(tmp_path, src, sum(len(x) for x in lines[:654]), "cut2.05n")
    assert len(open_file(whole).log.ephemeris) == 80


def test_cut_rtklib_pos(tmp_path: Path) -> None:
    src = shared_data("gnss_imu_walk_0827/gnss_1730_sf.pos")
    full = next(iter(open_file(src).solutions.values())).table
    op = open_file(_cut(tmp_path, src, src.stat().st_size // 2 + 11, "cut.pos"))
    sol = next(iter(op.solutions.values()))
    assert len(sol) == 267
    pd.testing.assert_frame_equal(sol.table, full.iloc[:267].reset_index(drop=True))
    assert "a solution line at line 269" in op.log.meta.extra["warnings"][0]
    assert sol.config["warnings"] == op.log.meta.extra["warnings"]
    # a short line in the middle is still an error
    lines = src.read_text().splitlines(keepends=True)
    bad = tmp_path / "bad.pos"
    bad.write_text("".join(lines[:100]) + lines[100][:30] + "\n" + "".join(lines[101:]))
    with pytest.raises(FormatError, match="line 101"):
        open_file(bad)


def test_cut_solution_csv(tmp_path: Path) -> None:
    lines = (ROOT / "sample_data" / "reference.csv").read_bytes().splitlines(keepends=True)
    whole = tmp_path / "whole.csv"
    whole.write_bytes(b"".join(lines[:1500]))
    full = next(iter(open_file(whole).solutions.values())).table
    cut = tmp_path / "cut.csv"
    cut.write_bytes(b"".join(lines[:1500]) + lines[1500][:8])  # 8 characters into a line
    op = open_file(cut)
    sol = next(iter(op.solutions.values()))
    pd.testing.assert_frame_equal(sol.table, full)
    assert "a CSV line at line 1501" in op.log.meta.extra["warnings"][0]
    short = tmp_path / "short.csv"  # the last line lacks fields but has its line end
    short.write_bytes(b"".join(lines[:1500]) + lines[1500][:8] + b"\n")
    assert len(next(iter(open_file(short).solutions.values()))) == len(full)


def test_small_cut_gzip_still_sniffed_and_read(tmp_path: Path) -> None:
    # the header is read through the same cut stream: it must give what it holds
    import gzip

    text = shared_data("rtklib_geonet_0759_3040/07590920.05n").read_bytes()[:6000]
    packed = gzip.compress(text, mtime=0)
    cut = tmp_path / "small.05n.gz"
    cut.write_bytes(packed[: len(packed) // 2])
    op = open_file(cut)
    assert op.format == "rinex" and op.log.ephemeris is not None
    assert len(op.log.ephemeris) >= 1
    assert "gzip stream ends early" in op.log.meta.extra["warnings"][0]
