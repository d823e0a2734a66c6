"""The reader registry: sniffing by content, folders, merging, unknown input."""

from __future__ import annotations

import gzip
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.errors import FormatError
from mavpost.formats import registry
from mavpost.formats.mcap import write_mcap
from mavpost.formats.registry import (
    READERS,
    Reader,
    expand_paths,
    open_file,
    open_log,
    register,
    sniff,
)
from mavpost.formats.solution_csv import write_solution_csv
from mavpost.log import FlightLog
from tests.datapaths import shared_data
from tests.unit.formats.sample_logs import full_log


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("reg")
    log, sols = full_log(np.random.default_rng(5), n_imu=300, n_scans=20)
    out = {
        "mcap": write_mcap(d / "flight.bin", log.replace(reference=None), sols),
        "csv": write_solution_csv(d / "truth.txt", log.reference),
    }
    gz = d / "truth.csv.gz"
    gz.write_bytes(gzip.compress(out["csv"].read_bytes()))
    out["csv_gz"] = gz
    out["log"] = log  # type: ignore[assignment]
    return out


def test_sniff_by_content_not_name(files: dict, tmp_path: Path) -> None:
    assert sniff(files["mcap"]) == "mcap"
    assert sniff(files["csv"]) == "solution_csv"
    assert sniff(files["csv_gz"]) == "solution_csv"
    other = tmp_path / "notes.mcap"
    other.write_text("just some text\n")
    assert sniff(other) is None


def test_ubx_is_registered() -> None:
    path = shared_data("ubx_fixtures/pygpsdata-RXMRAWX.log")
    assert sniff(path) == "ubx"


def test_open_log_merges(files: dict) -> None:
    log = open_log([files["mcap"], files["csv_gz"]])
    src: FlightLog = files["log"]
    pd.testing.assert_frame_equal(log.imu, src.imu)
    assert log.reference is not None
    np.testing.assert_array_max_ulp(log.reference.table["lat_rad"].to_numpy(),
                                    src.reference.table["lat_rad"].to_numpy(), maxulp=2)
    assert log.meta.sources[-2:] == (str(files["mcap"]), str(files["csv_gz"]))
    assert "skipped_files" not in log.meta.extra


def test_open_file_keeps_solutions(files: dict) -> None:
    op = open_file(files["mcap"])
    assert op.format == "mcap" and set(op.solutions) == {"eskf20", "spp"}
    assert op.header is None
    op = open_file(files["csv"])
    assert op.format == "solution_csv" and list(op.solutions) == ["truth"]
    assert op.log.channels() == []


def test_folder_skips_and_reports(files: dict, tmp_path: Path) -> None:
    shutil.copy(files["mcap"], tmp_path / "a.mcap")
    shutil.copy(files["csv"], tmp_path / "b.csv")
    (tmp_path / "README.md").write_text("# about this flight\n")
    (tmp_path / ".hidden").write_bytes(b"\x00\x01")
    (tmp_path / "sub").mkdir()
    np.savez(tmp_path / "truth.npz", a=np.zeros(3), b=np.ones(2))  # a zip of two files
    exp = expand_paths([tmp_path])
    assert [(p.name, f) for p, f in exp.files] == [("a.mcap", "mcap"), ("b.csv", "solution_csv")]
    assert [p.name for p in exp.skipped] == ["README.md", "truth.npz"]
    log = open_log([tmp_path])
    assert log.meta.extra["skipped_files"] == [str(tmp_path / "README.md"),
                                               str(tmp_path / "truth.npz")]
    assert log.imu is not None and log.reference is not None


def test_unknown_and_missing(tmp_path: Path) -> None:
    junk = tmp_path / "junk.dat"
    junk.write_bytes(b"\x00\x01\x02garbage" * 10)
    with pytest.raises(FormatError, match=r"junk\.dat, byte 0: unknown format: not .*MCAP "
                       r"\(mavpost container\), .*solution CSV, RTKLIB solution \(\.pos\).*; "
                       r"first bytes b'\\x00\\x01"):
        open_log([junk])
    empty = tmp_path / "empty.o"
    empty.write_bytes(b"")
    with pytest.raises(FormatError, match=r"empty\.o: empty file"):
        open_file(empty)
    with pytest.raises(FormatError, match="no such file"):
        open_log([tmp_path / "nope"])
    d = tmp_path / "d"
    d.mkdir()
    (d / "x.txt").write_text("hello\n")
    with pytest.raises(FormatError, match=r"no file in this folder .*files: x\.txt"):
        expand_paths([d])


def test_broken_file_error_comes_from_the_reader(files: dict, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = files["mcap"].read_bytes()
    cut.write_bytes(data[: len(data) // 3])
    assert sniff(cut) == "mcap"
    with pytest.raises(FormatError, match=r"cut\.mcap, byte \d+: truncated MCAP"):
        open_log([cut])


def test_register_order_and_replace(tmp_path: Path) -> None:
    saved = dict(READERS)
    try:
        calls: list[str] = []

        def claim(path: Path, head: bytes) -> bool:
            calls.append(path.name)
            return head.startswith(b"MAGIC")

        def read(path: Path) -> FlightLog:
            return FlightLog()

        register(Reader("magic", "magic test format", claim, read), before=next(iter(READERS)))
        assert next(iter(READERS)) == "magic"
        f = tmp_path / "m"
        f.write_bytes(b"MAGIC and more")
        assert sniff(f) == "magic" and calls == ["m"]
        register(Reader("magic", "magic v2", claim, read))
        assert list(READERS)[-1] == "magic" and READERS["magic"].description == "magic v2"
    finally:
        READERS.clear()
        READERS.update(saved)
    assert "magic" not in registry.READERS


def test_rinex_is_registered_with_header_facts() -> None:
    obs = shared_data("rtklib_geonet_0759_3040/30400920.05o")
    nav = shared_data("rtklib_geonet_0759_3040/30400920.05n")
    crx = shared_data("igs_nya1_2024124/NYA100NOR_S_20241240000_01D_30S_MO.crx.gz")
    assert sniff(obs) == sniff(nav) == sniff(crx) == "rinex"
    op = open_file(obs)
    assert op.format == "rinex" and op.header is not None
    assert op.header["kind"] == "obs" and op.header["marker"] == "3040"
    log = open_log([obs, nav])  # one flight: observations + ephemerides merged
    assert log.gnss_obs is not None and log.ephemeris is not None
    assert log.meta.sources == (str(obs), str(nav))
