"""``mavpost inspect`` end to end: real files, --json, broken files → one line and exit ≠ 0."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.mcap import write_mcap
from mavpost.formats.solution_csv import write_solution_csv
from tests.datapaths import SHARED_DATA as SHARED
from tests.datapaths import shared_data
from tests.unit.formats.sample_logs import full_log


def run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, ["inspect", *args])
    return res.exit_code, res.stdout, res.stderr


def assert_one_line_error(code: int, out: str, err: str, name: str, where: str) -> None:
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mavpost: error: ") and name in lines[0] and where in lines[0]
    assert "Traceback" not in out + err


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("flight")
    log, sols = full_log(np.random.default_rng(11), n_imu=1000, n_scans=50)
    return {"mcap": write_mcap(d / "flight.mcap", log, sols),
            "csv": write_solution_csv(d / "eskf.csv", sols["eskf20"])}


def test_mcap_text(flight: dict[str, Path]) -> None:
    code, out, err = run(str(flight["mcap"]))
    assert code == 0, err
    assert out.startswith(f"== {flight['mcap']} (mcap) ==")
    for needle in ("imu: 940 samples", "100 Hz", "laser: 50 scans of 91 beams",
                   "gnss_obs: 20 epochs", "solution eskf20 ('eskf20')", "reference 'truth'"):
        assert needle in out, needle


def test_json_one_block_per_file(flight: dict[str, Path]) -> None:
    code, out, err = run(str(flight["mcap"]), str(flight["csv"]), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert [f["format"] for f in doc["files"]] == ["mcap", "solution_csv"]
    assert doc["files"][0]["channels"]["imu"]["rows"] == 940
    assert doc["files"][1]["solutions"]["eskf20"]["rows"] == 100
    assert doc["skipped"] == []


def test_folder_lists_skipped(flight: dict[str, Path], tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_bytes(flight["csv"].read_bytes())
    (tmp_path / "notes.txt").write_text("flown on a windy day\n")
    code, out, _ = run(str(tmp_path))
    assert code == 0
    assert "(solution_csv) ==" in out and "skipped (no reader claims them):" in out
    assert "notes.txt" in out


def test_ubx(tmp_path: Path) -> None:
    path = shared_data("gnss_imu_walk_0827/gnss_1730.ubx")
    code, out, err = run(str(path), "--json")
    assert code == 0, err
    obs = json.loads(out)["files"][0]["channels"]["gnss_obs"]
    assert obs["epochs"] == 536 and obs["interval_s"] == pytest.approx(0.25)
    assert obs["systems"] == ["G", "E", "C", "S"]


def test_truncated_mcap(flight: dict[str, Path], tmp_path: Path) -> None:
    data = flight["mcap"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert_one_line_error(*run(str(cut)), name="cut.mcap", where="byte ")


def test_garbled_csv(flight: dict[str, Path], tmp_path: Path) -> None:
    lines = flight["csv"].read_text().splitlines()
    lines[10] = lines[10].replace(",", ";", 3)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    assert_one_line_error(*run(str(bad)), name="bad.csv", where="line 11")


def test_unknown_file(tmp_path: Path) -> None:
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(64)))
    assert_one_line_error(*run(str(junk)), name="junk.bin", where="unknown format")


# --- RINEX: every file in the shared data, checked against the files' own text ----------------

RINEX_OBS = [
    "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
    "epn_esbc_2020177/ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
    "rtklib_geonet_0759_3040/07590920.05o",
    "rtklib_geonet_0759_3040/30400920.05o",
]
RINEX_NAV = [
    "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz",
    "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_EN.rnx.gz",
    "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_CN.rnx.gz",
    "epn_esbc_2020177/ESBC00DNK_R_20201770000_01D_MN.rnx.gz",
    "rtklib_geonet_0759_3040/07590920.05n",
    "rtklib_geonet_0759_3040/30400920.05n",
]


def rinex_text(path: Path) -> list[str]:
    """The file's lines, expanded independently of mavpost (hatanaka: gzip + CRX)."""
    import hatanaka

    data = hatanaka.decompress(path.read_bytes())
    text = data.decode("latin-1") if isinstance(data, bytes) else data
    return text.splitlines()


def count_obs(lines: list[str]) -> dict[str, object]:
    """Header obs types, epochs and satellites per system, counted from the text itself."""
    end = next(i for i, ln in enumerate(lines) if ln[60:].strip() == "END OF HEADER")
    version = float(lines[0][:9])
    types: dict[str, list[str]] = {}
    sys_now = ""
    for ln in lines[:end]:
        label = ln[60:].strip()
        if label == "SYS / # / OBS TYPES":
            if ln[0] != " ":
                sys_now = ln[0]
                types[sys_now] = []
            types[sys_now] += ln[7:60].split()
        elif label == "# / TYPES OF OBSERV":
            types.setdefault(lines[0][40] if lines[0][40] != " " else "G", []).extend(
                ln[6:60].split())
    epochs = 0
    sats: dict[str, set[str]] = {}
    i = end + 1
    while i < len(lines):
        ln = lines[i]
        if version >= 3:
            flag, n = int(ln[31]), int(ln[32:35])
            ids = [lines[i + 1 + k][:3] for k in range(n)] if flag <= 1 else []
            i += 1 + n
        else:
            flag, n = int(ln[28]), int(ln[29:32])
            if flag > 1:
                ids = []
                i += 1 + n
            else:
                cont = (n - 1) // 12
                head = ln[32:68] + "".join(lines[i + 1 + k][32:68] for k in range(cont))
                ids = [head[3 * k:3 * k + 3] for k in range(n)]
                ids = [("G" if s[0] == " " else s[0]) + s[1:] for s in ids]
                per_sat = (len(next(iter(types.values()))) + 4) // 5
                i += 1 + cont + n * per_sat
        if flag <= 1:
            epochs += 1
            for s in ids:
                sats.setdefault(s[0], set()).add(s[0] + s[1:].replace(" ", "0"))
    return {"types": types, "epochs": epochs, "sats": sats}


@pytest.fixture(scope="module")
def rinex_json() -> dict[str, dict]:
    """``inspect --json`` of every RINEX file present, in one run."""
    paths = [p for p in (SHARED / r for r in RINEX_OBS + RINEX_NAV) if p.exists()]
    if not paths:
        pytest.skip(f"no shared RINEX data under {SHARED}")
    code, out, err = run(*map(str, paths), "--json")
    assert code == 0, err
    return {Path(f["path"]).name: f for f in json.loads(out)["files"]}


@pytest.mark.parametrize("rel", RINEX_OBS)
def test_rinex_obs_matches_the_file(rel: str, rinex_json: dict[str, dict]) -> None:
    path = shared_data(rel)
    doc = rinex_json[path.name]
    assert doc["format"] == "rinex"
    truth = count_obs(rinex_text(path))
    obs = doc["channels"]["gnss_obs"]
    assert obs["epochs"] == truth["epochs"]
    assert obs["interval_s"] == pytest.approx(30.0, abs=0.01)
    assert doc["header"]["interval_s"] == 30.0
    assert doc["header"]["obs_types"] == truth["types"]  # exactly as the header lists them
    counted = {s: set(v["ids"]) for s, v in obs["satellites"].items()}
    assert counted == truth["sats"]
    assert obs["systems"] == [s for s in "GRECJIS" if s in truth["sats"]]
    for s, types in obs["obs_types"].items():  # counted types are RINEX 3 codes
        assert all(len(t) == 3 and t[0] in "CLDS" for t in types), (s, types)


def test_rinex_known_facts(rinex_json: dict[str, dict]) -> None:
    nya = rinex_json.get("NYA100NOR_S_20241240000_01D_30S_MO.crx.gz")
    if nya is None:
        pytest.skip("NYA1 data absent")
    assert nya["channels"]["gnss_obs"]["epochs"] == 2880
    assert nya["channels"]["gnss_obs"]["systems"] == ["G", "R", "E", "C"]
    assert nya["header"]["obs_types"]["G"][:5] == ["C1C", "L1C", "D1C", "S1C", "C2W"]
    assert nya["header"]["marker"] == "NYA1" and nya["header"]["receiver"] == "TRIMBLE NETR9"
    assert nya["meta"]["approx_r_e_m"] == [1202434.1303, 252632.2212, 6237772.4351]
    s3040 = rinex_json["30400920.05o"]
    assert s3040["channels"]["gnss_obs"]["epochs"] == 120
    assert s3040["header"]["obs_types"] == {"G": ["L1", "C1", "L2", "P2"]}
    esbc = rinex_json["ESBC00DNK_R_20201770000_01D_MN.rnx.gz"]
    per = {**esbc["channels"]["ephemeris"]["per_system"],
           **esbc["channels"]["glonass_ephemeris"]["per_system"]}
    assert {s: v["records"] for s, v in per.items()} == {
        "G": 257, "E": 1602, "R": 510, "C": 357, "J": 15, "S": 2130}  # PROVENANCE.md


@pytest.mark.parametrize("rel", RINEX_NAV)
def test_rinex_nav_record_counts(rel: str, rinex_json: dict[str, dict]) -> None:
    path = shared_data(rel)
    lines = rinex_text(path)
    end = next(i for i, ln in enumerate(lines) if ln[60:].strip() == "END OF HEADER")
    v3 = float(lines[0][:9]) >= 3
    starts = [ln for ln in lines[end + 1:] if ln.strip() and (
        ln[0] in "GRECJIS" if v3 else ln[:2].strip() != "")]
    doc = rinex_json[path.name]
    got = sum(doc["channels"].get(k, {}).get("records", 0)
              for k in ("ephemeris", "glonass_ephemeris"))
    assert got == len(starts)
    assert doc["header"]["kind"] == "nav"


def test_rinex_text_output() -> None:
    path = shared_data("rtklib_geonet_0759_3040/30400920.05o")
    code, out, err = run(str(path))
    assert code == 0, err
    for needle in ("gnss_obs: 120 epochs", "interval 30 s", "systems G; satellites G 12",
                   "obs types (counted) G: C1C L1C C2W L2W",
                   "obs types (header) G: L1 C1 L2 P2", "marker: 3040",
                   "receiver: TRIMBLE 5700", "interval_s: 30.0"):
        assert needle in out, needle


def _broken(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


def test_rinex_broken_files(tmp_path: Path) -> None:
    src = shared_data("rtklib_geonet_0759_3040/30400920.05o").read_bytes()
    lines = src.split(b"\n")
    garbled = list(lines)
    garbled[300] = garbled[300][:20] + b"xx.yyy" + garbled[300][26:]
    missing = list(lines)
    del missing[400]
    # a file cut by a power loss is read to its last complete epoch, with a warning
    code, out, _ = run(str(_broken(tmp_path, "cut.05o", src[:40000])))
    assert code == 0
    warn = [ln for ln in out.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "cut.05o: the file ends inside the epoch record of line" in warn[0]
    cases = {
        "garbled.05o": (b"\n".join(garbled), "line 301"),
        "missing.05o": (b"\n".join(missing), "line 402"),
        "header.05o": (src[:900], "line 12"),
    }
    for name, (data, where) in cases.items():
        assert_one_line_error(*run(str(_broken(tmp_path, name, data))), name=name, where=where)


def test_rinex_truncated_gzip(tmp_path: Path) -> None:
    src = shared_data("igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz").read_bytes()
    p = _broken(tmp_path, "cut.rnx.gz", src[: len(src) // 2])
    code, out, err = run(str(p))  # read up to the cut, with the warnings naming it
    assert code == 0, err
    assert "ephemeris:" in out
    assert "warning: " + str(p) + ": the gzip stream ends early at compressed byte" in out
    assert "ends inside the record of G23 that starts at line 824" in out


# --- many paths: what can be read is summarised, what cannot is listed with the reason -----

NAV_FILE = Path(__file__).resolve().parents[2] / "sample_data" / "flight.nav"


def test_an_unreadable_file_does_not_stop_the_others(tmp_path: Path) -> None:
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x07\x12\x35 no log of any kind " + bytes(100))
    code, out, err = run(str(bad), str(NAV_FILE))
    assert code == 0, err
    assert f"== {NAV_FILE} (rinex) ==" in out and "ephemeris:" in out
    assert f"unreadable:\n  {bad}, byte 0: unknown format" in out
    code, out, err = run(str(bad), str(NAV_FILE), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert [f["path"] for f in doc["files"]] == [str(NAV_FILE)]
    assert [u["path"] for u in doc["unreadable"]] == [str(bad)]
    assert "unknown format" in doc["unreadable"][0]["error"]


def test_nothing_readable_exits_non_zero_listing_each(tmp_path: Path) -> None:
    a, b = tmp_path / "a.bin", tmp_path / "b.ulg"
    a.write_bytes(bytes(range(64)))
    b.write_bytes(b"ULog\x01" + bytes(64))
    code, out, err = run(str(a), str(b), "--json")
    assert code == 2
    doc = json.loads(out)  # the JSON still says what could not be read, and why
    assert doc["files"] == [] and [u["path"] for u in doc["unreadable"]] == [str(a), str(b)]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "nothing could be read" in lines[0]
    assert "a.bin" in lines[0] and "b.ulg" in lines[0]


def test_folders_are_searched_recursively(flight: dict[str, Path], tmp_path: Path) -> None:
    top = tmp_path / "flights"
    (top / "day1" / "gnss").mkdir(parents=True)
    (top / "day2").mkdir()
    (top / "day1" / "gnss" / "flight.nav").write_bytes(NAV_FILE.read_bytes())
    (top / "day2" / "eskf.csv").write_bytes(flight["csv"].read_bytes())
    (top / "day2" / "eskf.json").write_bytes(flight["csv"].with_suffix(".json").read_bytes())
    (top / "day2" / "notes.txt").write_text("calm\n")
    header = NAV_FILE.read_text().splitlines(keepends=True)[:3]  # cut inside the header
    (top / "day2" / "cut.nav").write_text("".join(header))
    code, out, err = run(str(top), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert [Path(f["path"]).name for f in doc["files"]] == ["flight.nav", "eskf.csv"]
    assert [Path(u["path"]).name for u in doc["unreadable"]] == ["cut.nav"]
    assert "line 4" in doc["unreadable"][0]["error"]
    assert [Path(s).name for s in doc["skipped"]] == ["notes.txt"]
    code, out, err = run(str(top), "--no-recursive")
    assert code == 2 and "files: none" not in err
    assert "2 sub-folders" in err and "without --no-recursive" in err


def test_empty_folder_tree_says_so(tmp_path: Path) -> None:
    (tmp_path / "a" / "b").mkdir(parents=True)
    code, _, err = run(str(tmp_path))
    assert code == 2 and "files: none" not in err
    assert "holds no files" in err


def test_progress_goes_to_stderr_only(flight: dict[str, Path]) -> None:
    quiet = run(str(flight["csv"]))
    code, out, err = run(str(flight["csv"]), "--progress")
    assert code == 0 and out == quiet[1]
    assert "inspect: 1/1" in err and "eskf.csv" not in out.split("==")[0]
