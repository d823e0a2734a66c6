"""Broken RINEX files made from the real ones: each gives a FormatError naming file and line."""

from __future__ import annotations

import gzip
import re
from pathlib import Path

import pytest

from mavpost.errors import FormatError
from mavpost.formats._io import open_bytes
from mavpost.formats.rinex import read
from mavpost.formats.rinex_nav import read_nav
from mavpost.formats.rinex_obs import read_obs
from tests.datapaths import shared_data

NYA1 = "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_30S_MO.crx.gz"
NYA1_GN = "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz"
S3040 = "rtklib_geonet_0759_3040/30400920.05o"
S3040N = "rtklib_geonet_0759_3040/30400920.05n"


@pytest.fixture(scope="module")
def v3_lines() -> list[str]:
    """Header and the first 4 epochs of NYA1 (RINEX 3.05 text), with line ends."""
    lines = open_bytes(shared_data(NYA1)).decode("ascii").splitlines(keepends=True)
    idx = [i for i, ln in enumerate(lines) if ln.startswith(">")]
    return lines[:idx[4]]


@pytest.fixture(scope="module")
def v2_lines() -> list[str]:
    return shared_data(S3040).read_text().splitlines(keepends=True)


@pytest.fixture(scope="module")
def nav_lines() -> list[str]:
    return gzip.decompress(shared_data(NYA1_GN).read_bytes()).decode().splitlines(keepends=True)


def _write(tmp_path: Path, name: str, lines: list[str] | str) -> Path:
    p = tmp_path / name
    p.write_text(lines if isinstance(lines, str) else "".join(lines))
    return p


def _line_of(err: FormatError) -> int:
    m = re.match(r"line (\d+)", err.where)
    assert m, err.where
    return int(m.group(1))


def _expect(path: Path, line_no: int, reader=read) -> FormatError:
    with pytest.raises(FormatError) as ei:
        reader(path)
    err = ei.value
    assert err.path == str(path)
    assert _line_of(err) == line_no, str(err)
    assert "\n" not in str(err)
    return err


def _epochs(lines: list[str]) -> list[int]:
    return [i for i, ln in enumerate(lines) if ln.startswith(">")]


# --- RINEX 3 observations ------------------------------------------------------------------


def test_v3_reads_clean(tmp_path, v3_lines):
    lg = read_obs(_write(tmp_path, "ok.rnx", v3_lines))
    assert len(lg.gnss_epochs) == 4


def _expect_cut(path: Path, n_epochs: int, line_no: int) -> None:
    """A file cut by a power loss reads to its last complete epoch with one warning."""
    lg = read_obs(path)
    assert len(lg.gnss_epochs) == n_epochs
    warn = lg.meta.extra["warnings"]
    assert len(warn) == 1, warn
    assert f"ends inside the epoch record of line {line_no} at byte" in warn[0]
    assert "read up to the last complete epoch" in warn[0] and "GPST" in warn[0]
    byte = int(re.search(r"at byte (\d+)", warn[0]).group(1))
    assert path.read_bytes()[byte:].split(b"\n", 1)[0] == \
        path.read_text().splitlines()[line_no - 1].encode()


def test_v3_cut_mid_line(tmp_path, v3_lines):
    last = len(v3_lines) - 1  # a satellite line of the last epoch
    cut = [*v3_lines[:last], v3_lines[last][:26]]  # inside the second value
    _expect_cut(_write(tmp_path, "cut.rnx", cut), 3, _epochs(v3_lines)[3] + 1)


def test_v3_cut_inside_a_value_keeps_line_end(tmp_path, v3_lines):
    i = _epochs(v3_lines)[1] + 3
    bad = list(v3_lines)
    bad[i] = bad[i][:30] + "\n"  # 'G23  24908704.625   130896122' : the phase loses digits
    err = _expect(_write(tmp_path, "cut2.rnx", bad), i + 1)
    assert "not a number" in err.what


def test_v3_cut_mid_record(tmp_path, v3_lines):
    e = _epochs(v3_lines)[3]
    cut = v3_lines[:e + 5]  # epoch line and only 4 of its satellite lines
    _expect_cut(_write(tmp_path, "rec.rnx", cut), 3, e + 1)
    cut = [*v3_lines[:e], v3_lines[e][:20]]  # inside the epoch line
    _expect_cut(_write(tmp_path, "rec2.rnx", cut), 3, e + 1)
    first = _epochs(v3_lines)[0]
    with pytest.raises(FormatError, match="ends inside its first epoch record"):
        read_obs(_write(tmp_path, "rec3.rnx", v3_lines[:first + 3]))


def test_v3_garbled_numeric_field(tmp_path, v3_lines):
    i = _epochs(v3_lines)[2] + 7
    bad = list(v3_lines)
    ln = bad[i]
    bad[i] = ln[:24] + "x" + ln[25:]  # a digit of the L1C phase
    err = _expect(_write(tmp_path, "garbled.rnx", bad), i + 1)
    assert ln[:3] in err.what and "L1C" in err.what


def test_v3_garbled_lli(tmp_path, v3_lines):
    i = _epochs(v3_lines)[1] + 1
    bad = list(v3_lines)
    ln = bad[i]
    bad[i] = ln[:33] + "*" + ln[34:]  # the LLI digit of the first phase
    err = _expect(_write(tmp_path, "lli.rnx", bad), i + 1)
    assert "loss-of-lock" in err.what


def test_v3_missing_end_of_header(tmp_path, v3_lines):
    i = next(k for k, ln in enumerate(v3_lines) if "END OF HEADER" in ln)
    bad = v3_lines[:i] + v3_lines[i + 1:]
    err = _expect(_write(tmp_path, "noeoh.rnx", bad), i + 1)  # the first epoch line
    assert "END OF HEADER" in err.what


def test_v3_corrupt_epoch_line(tmp_path, v3_lines):
    e = _epochs(v3_lines)[2]
    bad = list(v3_lines)
    bad[e] = bad[e][:7] + "13" + bad[e][9:]  # month 13
    _expect(_write(tmp_path, "ep.rnx", bad), e + 1)
    bad[e] = bad[e][:20] + "x" + bad[e][21:]  # a letter in the seconds
    _expect(_write(tmp_path, "ep2.rnx", bad), e + 1)


def test_v3_fewer_satellite_lines_than_announced(tmp_path, v3_lines):
    e = _epochs(v3_lines)[1]
    bad = v3_lines[:e + 4] + v3_lines[e + 5:]  # one satellite line of epoch 2 removed
    err = _expect(_write(tmp_path, "few.rnx", bad), e + 1)
    assert "announces" in err.what


def test_v3_extra_satellite_line(tmp_path, v3_lines):
    e = _epochs(v3_lines)[2]
    bad = [*v3_lines[:e], v3_lines[e - 1], *v3_lines[e:]]
    _expect(_write(tmp_path, "extra.rnx", bad), e + 1)


def test_v3_unknown_system_letter(tmp_path, v3_lines):
    i = _epochs(v3_lines)[1] + 2
    bad = list(v3_lines)
    bad[i] = "J" + bad[i][1:]  # no SYS / # / OBS TYPES for QZSS in this header
    err = _expect(_write(tmp_path, "sys.rnx", bad), i + 1)
    assert "'J'" in err.what


def test_v3_too_many_fields(tmp_path, v3_lines):
    i = _epochs(v3_lines)[0] + 1
    bad = list(v3_lines)
    bad[i] = bad[i].rstrip("\n") + "  12345678.123  \n"
    _expect(_write(tmp_path, "wide.rnx", bad), i + 1)


def test_bad_hatanaka_file(tmp_path):
    raw = gzip.decompress(shared_data(NYA1).read_bytes())
    lines = raw.split(b"\n")
    # garble the compressed data of the first epoch's satellite records
    k = next(i for i, ln in enumerate(lines) if ln.startswith(b">"))
    lines[k + 3] = b"&&&&not hatanaka&&&&"
    p = tmp_path / "bad.crx"
    p.write_bytes(b"\n".join(lines[:400]))
    with pytest.raises(FormatError) as ei:
        read(p)
    assert ei.value.path == str(p)


def test_truncated_gzip(tmp_path):
    data = shared_data(NYA1_GN).read_bytes()
    p = tmp_path / "cut.rnx.gz"
    p.write_bytes(data[: len(data) // 2])
    log = read(p)  # read up to the cut, with the warnings of the stream and the record
    assert log.ephemeris is not None and len(log.ephemeris) > 50
    assert "gzip stream ends early" in log.meta.extra["warnings"][0]
    assert "ends inside the record of" in log.meta.extra["warnings"][1]


# --- RINEX 2 observations -----------------------------------------------------------------


def _v2_epochs(lines: list[str]) -> list[int]:
    return [i for i, ln in enumerate(lines) if ln[:3] == " 05" and ln[26:29] == "  0"]


def test_v2_garbled_value(tmp_path, v2_lines):
    i = _v2_epochs(v2_lines)[5] + 3
    bad = list(v2_lines)
    bad[i] = bad[i][:20] + "?" + bad[i][21:]
    err = _expect(_write(tmp_path, "g.05o", bad), i + 1)
    assert "C1" in err.what


def test_v2_cut_mid_record(tmp_path, v2_lines):
    e = _v2_epochs(v2_lines)[10]
    _expect_cut(_write(tmp_path, "c.05o", v2_lines[:e + 4]), 10, e + 1)


def test_v2_cut_mid_line(tmp_path, v2_lines):
    e = _v2_epochs(v2_lines)[10]
    cut = [*v2_lines[:e + 4], v2_lines[e + 4][:40]]
    _expect_cut(_write(tmp_path, "c2.05o", cut), 10, e + 1)


def test_v2_missing_satellite_line(tmp_path, v2_lines):
    e = _v2_epochs(v2_lines)[10]
    bad = v2_lines[:e + 2] + v2_lines[e + 3:]
    nxt = _v2_epochs(v2_lines)[11]
    # the record now swallows the next epoch line, and an epoch line is expected one line
    # after it (line nxt + 1 of the broken file), where a data line is
    _expect(_write(tmp_path, "m.05o", bad), nxt + 1)


def test_v2_characters_beyond_the_fields(tmp_path, v2_lines):
    e = _v2_epochs(v2_lines)[4]
    bad = list(v2_lines)
    bad[e + 2] = bad[e + 2].rstrip("\n").ljust(64) + "  123.456\n"  # a 5th field of 4
    err = _expect(_write(tmp_path, "w.05o", bad), e + 3)
    assert "more than the 4 observations" in err.what


def test_v2_missing_end_of_header(tmp_path, v2_lines):
    i = next(k for k, ln in enumerate(v2_lines) if "END OF HEADER" in ln)
    bad = v2_lines[:i] + v2_lines[i + 1:]
    _expect(_write(tmp_path, "h.05o", bad), i + 1)


def test_v2_corrupt_epoch_line(tmp_path, v2_lines):
    e = _v2_epochs(v2_lines)[3]
    bad = list(v2_lines)
    bad[e] = bad[e][:4] + "x4" + bad[e][6:]
    _expect(_write(tmp_path, "e.05o", bad), e + 1)


# --- navigation ---------------------------------------------------------------------------


def _nav_records(lines: list[str]) -> list[int]:
    body = next(k for k, ln in enumerate(lines) if "END OF HEADER" in ln) + 1
    return [i for i, ln in enumerate(lines) if i >= body and ln[:1] == "G"]


def test_nav_cut_mid_record(tmp_path, nav_lines):
    r = _nav_records(nav_lines)[3]
    log = read_nav(_write(tmp_path, "n.rnx", nav_lines[:r + 5]))  # the first 3 records
    assert len(log.ephemeris) == 3
    assert f"starts at line {r + 1}" in log.meta.extra["warnings"][0]


def test_nav_cut_mid_line(tmp_path, nav_lines):
    r = _nav_records(nav_lines)[3]
    cut = [*nav_lines[:r + 5], nav_lines[r + 5][:33]]
    log = read_nav(_write(tmp_path, "n2.rnx", cut))
    assert len(log.ephemeris) == 3
    assert f"starts at line {r + 1}" in log.meta.extra["warnings"][0]
    # a record cut short in the middle of the file is still an error
    mid = [*nav_lines[:r + 5], *nav_lines[r + 8:]]
    _expect(_write(tmp_path, "n4.rnx", mid), r + 6, read_nav)


def test_nav_garbled_value(tmp_path, nav_lines):
    r = _nav_records(nav_lines)[2]
    bad = list(nav_lines)
    bad[r + 2] = bad[r + 2][:10] + "Q" + bad[r + 2][11:]
    _expect(_write(tmp_path, "n3.rnx", bad), r + 3, read_nav)


def test_nav_missing_line_inside(tmp_path, nav_lines):
    r = _nav_records(nav_lines)[2]
    bad = nav_lines[:r + 3] + nav_lines[r + 4:]
    err = _expect(_write(tmp_path, "n4.rnx", bad), r + 8, read_nav)
    assert "7 lines" in err.what


def test_nav_missing_end_of_header(tmp_path, nav_lines):
    i = next(k for k, ln in enumerate(nav_lines) if "END OF HEADER" in ln)
    _expect(_write(tmp_path, "n5.rnx", nav_lines[:i] + nav_lines[i + 1:]), i + 1, read_nav)


def test_nav_rinex4_is_refused(tmp_path, nav_lines):
    bad = list(nav_lines)
    bad[0] = "     4.01" + bad[0][9:]
    err = _expect(_write(tmp_path, "n6.rnx", bad), 1, read_nav)
    assert "RINEX 4" in err.what


def test_nav_v2_garbled_value(tmp_path):
    lines = shared_data(S3040N).read_text().splitlines(keepends=True)
    i = next(k for k, ln in enumerate(lines) if "END OF HEADER" in ln) + 4
    lines[i] = lines[i][:8] + "#" + lines[i][9:]
    _expect(_write(tmp_path, "v2.05n", lines), i + 1, read_nav)


def test_not_rinex(tmp_path):
    p = _write(tmp_path, "x.txt", "hello\nworld\n")
    with pytest.raises(FormatError):
        read(p)
