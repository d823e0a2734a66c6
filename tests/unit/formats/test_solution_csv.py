"""Solution CSV: round trip, header, and other tools' files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost import __version__
from mavpost.errors import FormatError
from mavpost.formats import solution_csv as sc
from mavpost.formats.solution_csv import read_solution_csv, write_solution_csv
from mavpost.log import NAV_SOLUTION, NavSolution
from tests.unit.formats.sample_logs import T0, solution

ANGLES = ["lat_rad", "lon_rad", "roll_rad", "pitch_rad", "yaw_rad",
          "roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad"]


@pytest.fixture
def sol() -> NavSolution:
    s = solution(T0 + np.arange(50) * 0.01 + 0.123456789, np.random.default_rng(3), "eskf20")
    s.table.loc[3, "yaw_rad"] = np.nan
    s.table.loc[4, "ve_sigma_mps"] = np.nan
    return s


def test_round_trip(tmp_path: Path, sol: NavSolution) -> None:
    path = write_solution_csv(tmp_path / "s.csv", sol)
    back = read_solution_csv(path)
    assert back.name == "eskf20" and back.config == dict(sol.config)
    assert list(back.table.columns) == list(sol.table.columns)
    a, b = sol.table, back.table
    for c in a.columns:
        if c in ANGLES:  # through degrees: within an ulp
            np.testing.assert_array_max_ulp(b[c].to_numpy(), a[c].to_numpy(), maxulp=2)
        else:
            np.testing.assert_array_equal(b[c].to_numpy(), a[c].to_numpy(), err_msg=c)
    # 1e-10 deg ≈ 1e-5 m was the least required; radians agree to ~1e-16 relative
    assert np.nanmax(np.abs(b["lat_rad"] - a["lat_rad"])) < 1e-15


def test_layout(tmp_path: Path, sol: NavSolution) -> None:
    path = write_solution_csv(tmp_path / "s.csv", sol)
    lines = path.read_text().splitlines()
    cols = lines[0].split(",")  # the header is the first line: no comment above it
    assert cols[:10] == ["t_gps_s", "gps_week", "tow_s", "lat_deg", "lat_sigma_m", "lon_deg",
                         "lon_sigma_m", "h_m", "h_sigma_m", "vn_mps"]
    assert cols[-2:] == ["bg_x_rps", "clk_m"]
    assert {"roll_sigma_deg", "yaw_deg", "vd_sigma_mps"} <= set(cols)
    assert not any(ln.startswith("#") for ln in lines)
    first = dict(zip(cols, lines[1].split(","), strict=True))
    row = sol.table.iloc[0]
    assert float(first["lat_deg"]) == np.degrees(row["lat_rad"])
    assert float(first["lat_sigma_m"]) == row["pn_sigma_m"]
    assert float(first["t_gps_s"]) == row["t_gps_s"]
    week, tow = divmod(row["t_gps_s"], 604800.0)
    assert int(first["gps_week"]) == int(week)
    assert float(first["tow_s"]) == pytest.approx(tow, abs=1e-9)
    assert lines[4].split(",")[cols.index("yaw_deg")] == "nan"
    # the configuration sits in the sidecar SOLUTION.json beside the CSV
    side = json.loads((tmp_path / "s.json").read_text())
    assert side["solution"] == "eskf20" and side["csv"] == "s.csv"
    assert side["config"] == {"filter": "eskf20", "q": [0.001, 2.5], "n": 3}
    assert side["mavpost"] == __version__ and side["rows"] == len(sol)
    assert side["columns"]["gps_week"] and side["columns"]["lat_sigma_m"]


def test_a_plain_csv_reader_reads_it(tmp_path: Path, sol: NavSolution) -> None:
    path = write_solution_csv(tmp_path / "s.csv", sol)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(sol)
    assert float(rows[0]["lat_deg"]) == np.degrees(sol.table["lat_rad"].iloc[0])
    df = pd.read_csv(path)  # pandas defaults, no options
    assert len(df) == len(sol) and df["gps_week"].dtype.kind == "i"
    t = df["gps_week"].to_numpy() * 604800.0 + df["tow_s"].to_numpy()
    np.testing.assert_allclose(t, sol.table["t_gps_s"].to_numpy(), rtol=0, atol=1e-6)


def test_sidecar_other_names(tmp_path: Path, sol: NavSolution) -> None:
    assert sc.sidecar_path(tmp_path / "a.csv") == tmp_path / "a.json"
    assert sc.sidecar_path(tmp_path / "a.txt") == tmp_path / "a.json"
    assert sc.sidecar_path(tmp_path / "a.json") == tmp_path / "a.json.json"
    write_solution_csv(tmp_path / "x.json", sol)
    assert read_solution_csv(tmp_path / "x.json").config == dict(sol.config)


def test_without_its_sidecar_the_csv_still_reads(tmp_path: Path, sol: NavSolution) -> None:
    path = write_solution_csv(tmp_path / "s.csv", sol)
    (tmp_path / "s.json").unlink()
    back = read_solution_csv(path)
    assert back.name == "s" and back.config == {} and len(back) == len(sol)


def test_a_sidecar_of_another_file_is_ignored(tmp_path: Path, sol: NavSolution) -> None:
    path = write_solution_csv(tmp_path / "s.csv", sol)
    (tmp_path / "s.json").write_text('{"comment": "some other tool\'s file"}')
    back = read_solution_csv(path)
    assert back.name == "s" and back.config == {}


def test_bad_sidecar_names_the_sidecar(tmp_path: Path, sol: NavSolution) -> None:
    path = write_solution_csv(tmp_path / "s.csv", sol)
    (tmp_path / "s.json").write_text('{"csv": "s.csv", "config": [1, 2')
    with pytest.raises(FormatError, match=r"s\.json: .*JSON"):
        read_solution_csv(path)


def test_files_of_the_earlier_layout_still_read(tmp_path: Path) -> None:
    p = tmp_path / "old.csv"
    p.write_text("# mavpost 0.1.0 solution spp; config: {\"filter\": \"spp\"}\n"
                 "t_gps_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,"
                 "yaw_deg\n1000.5,10,20,30,1,2,3,0,0,90\n")
    s = read_solution_csv(p)
    assert s.name == "spp" and s.config == {"filter": "spp"} and len(s) == 1


def test_missing_sigmas_and_other_tools(tmp_path: Path) -> None:
    p = tmp_path / "other.csv"
    p.write_text("# exported by sometool\n"
                 "t_gps_s, lat_deg, lon_deg, h_m, vn_mps, ve_mps, vd_mps, roll_deg, pitch_deg, "
                 "yaw_deg, mode\n"
                 "1000.5, 10.0, 20.0, 30.0, 1, 2, 3, 0, 0, 90, FIX\n"
                 "1001.0, 10.0, 20.0, 30.0, 1, 2, 3, 0, 0, nan, FLOAT\n")
    s = read_solution_csv(p)
    assert s.name == "other" and s.config == {}
    assert s.table["yaw_rad"].iloc[0] == pytest.approx(np.pi / 2)
    assert np.isnan(s.table["yaw_rad"].iloc[1])
    assert list(s.table["mode"]) == ["FIX", "FLOAT"]
    assert "pn_sigma_m" not in s.table.columns
    assert set(NAV_SOLUTION.required) <= set(s.table.columns)
    assert sc.sniff(p, p.read_bytes()[:4096])


def test_missing_columns(tmp_path: Path) -> None:
    p = tmp_path / "pos.csv"
    p.write_text("% rtklib\ntime,lat,lon\n1,2,3\n")
    with pytest.raises(FormatError, match=r"pos\.csv, line 1: not a solution CSV: missing "
                       r"columns t_gps_s, lat_deg, .* \(the header has % rtklib\)") as err:
        read_solution_csv(p)
    assert "yaw_deg" in str(err.value)
    assert not sc.sniff(p, p.read_bytes())


def test_truncated_last_line(tmp_path: Path, sol: NavSolution) -> None:
    text = write_solution_csv(tmp_path / "s.csv", sol).read_text()
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: len(text) - 40])
    n_lines = len(text[: len(text) - 40].splitlines())
    got = read_solution_csv(cut)  # the cut last line is left out with a warning
    assert len(got) == len(sol) - 1
    assert f"cut.csv: the file ends inside a CSV line at line {n_lines}" in \
        got.config["warnings"][0]
    lines = text.splitlines(keepends=True)
    mid = tmp_path / "mid.csv"
    mid.write_text("".join(lines[:8]) + lines[8][:30] + "\n" + "".join(lines[9:]))
    with pytest.raises(FormatError, match=r"mid\.csv, line 9: \d+ fields where the "
                       r"header has 23 \(truncated"):
        read_solution_csv(mid)


def test_not_a_number(tmp_path: Path, sol: NavSolution) -> None:
    lines = write_solution_csv(tmp_path / "s.csv", sol).read_text().splitlines()
    fields = lines[7].split(",")
    fields[5] = "12.3.4"
    lines[7] = ",".join(fields)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"bad\.csv, line 8: column lon_deg: '12\.3\.4' is not"):
        read_solution_csv(bad)


def test_empty_and_binary(tmp_path: Path) -> None:
    e = tmp_path / "e.csv"
    e.write_text("")
    with pytest.raises(FormatError, match="no column header"):
        read_solution_csv(e)
    b = tmp_path / "b.csv"
    b.write_bytes(b"\x89MCAP\xff\xfe")
    with pytest.raises(FormatError, match="UTF-8"):
        read_solution_csv(b)


def test_header_only_and_registry_views(tmp_path: Path, sol: NavSolution) -> None:
    empty = NavSolution(sol.table.iloc[:0], name="none")
    back = read_solution_csv(write_solution_csv(tmp_path / "n.csv", empty))
    assert len(back) == 0 and back.name == "none"
    path = write_solution_csv(tmp_path / "s.csv", sol)
    log = sc.read(path)
    assert log.reference is not None and log.reference.name == "eskf20"
    empty_log, sols = sc.read_all(path)
    assert empty_log.channels() == [] and list(sols) == ["eskf20"]
    pd.testing.assert_frame_equal(sols["eskf20"].table, log.reference.table)


def test_unclosed_quote_is_a_format_error(tmp_path: Path, sol: NavSolution) -> None:
    # found by the fuzz run: a flipped byte that opens a quoted field never closed
    lines = write_solution_csv(tmp_path / "s.csv", sol).read_text().splitlines()
    k = lines[9].index(",") + 1
    lines[9] = lines[9][:k] + '"' + lines[9][k + 1:]
    bad = tmp_path / "quote.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"quote\.csv, line \d+\.\.: the CSV does not parse"):
        read_solution_csv(bad)
