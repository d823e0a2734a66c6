"""Output locations are checked before any work, with one line saying what is wrong; one
rule for missing folders in every command that writes; runs without any position fail;
observation files of different receivers are refused unless asked for."""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.errors import ConfigError
from mavpost.fileio import check_output_dir, check_output_file
from mavpost.sample_data import sample_data_dir
from tests.datapaths import shared_data

SAMPLE = sample_data_dir()
OBS, NAV = str(SAMPLE / "flight.obs"), str(SAMPLE / "flight.nav")


def run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, list(args))
    return res.exit_code, res.stdout, res.stderr


def can_write(d: Path) -> bool:
    try:
        fd, name = tempfile.mkstemp(dir=d)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


@pytest.fixture
def locked(tmp_path: Path) -> Path:
    """A folder this user cannot write in (a chmod 555 one; /sys for root)."""
    d = tmp_path / "locked"
    d.mkdir()
    d.chmod(0o555)
    if not can_write(d):
        yield d
    elif Path("/sys").is_dir() and not can_write(Path("/sys")):
        yield Path("/sys")
    else:
        pytest.skip("no folder this user cannot write in")
    d.chmod(0o755)


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Reading any log or running the demo fails the test: the check must come first."""
    def boom(*_a: object, **_k: object) -> None:
        raise AssertionError("the work started before the output location was checked")
    # the modules that bind open_log by name are imported before it is replaced
    monkeypatch.setattr("mavpost.demo.run_demo", boom)
    monkeypatch.setattr("mavpost.sim.flight.simulate_flight", boom)
    monkeypatch.setattr("mavpost.formats.registry.open_log", boom)


def assert_refused(code: int, out: str, err: str, *needles: str) -> None:
    assert code == 2, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mavpost: error: "), err
    assert "internal error" not in err and "Traceback" not in out + err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def spp(out: str, *extra: str) -> tuple[int, str, str]:
    return run("process", "log", OBS, NAV, "--filter", "spp", "-o", out, *extra)


@pytest.mark.usefixtures("no_work")
def test_process_log_bad_outputs_are_refused_before_the_work(tmp_path: Path, locked: Path,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    assert_refused(*spp("/nonexistent_dir/out.csv"), "/nonexistent_dir", "does not exist",
                   "create it first")
    assert_refused(*spp(str(tmp_path)), "names a folder", "give a file name")
    monkeypatch.chdir(tmp_path)
    assert_refused(*spp("."), "names a folder")
    assert_refused(*spp(str(locked / "out.csv")), "cannot write in the folder", str(locked))
    (tmp_path / "file").write_text("x")
    assert_refused(*spp(str(tmp_path / "file" / "out.csv")), "is not a folder")
    assert_refused(*spp(OBS), "is one of the input files")
    (tmp_path / "s.json").mkdir()  # where the configuration would go
    assert_refused(*spp(str(tmp_path / "s.csv")), "configuration file beside -o",
                   "names a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "locked", "s.json"]


@pytest.mark.usefixtures("no_work")
def test_demo_and_simulate_follow_the_same_rule(tmp_path: Path, locked: Path) -> None:
    assert_refused(*run("demo", "-o", "/nonexistent/x/demo"), "/nonexistent/x",
                   "does not exist", "create it first")
    assert not Path("/nonexistent").exists()
    assert_refused(*run("demo", "-o", str(locked)), "cannot write")
    assert_refused(*run("demo", "-o", str(locked / "demo")), "cannot write")
    (tmp_path / "f").write_text("x")
    assert_refused(*run("demo", "-o", str(tmp_path / "f")), "is not a folder")
    assert_refused(*run("simulate", "flight", str(tmp_path / "a" / "b"), "--no-progress"),
                   "does not exist")
    assert_refused(*run("simulate", "flight", str(tmp_path / "out"), "--figure",
                        str(tmp_path / "nodir" / "fig.png")), "does not exist")


def test_read_only_file_system_is_one_line(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    def erofs(*_a: object, **_k: object) -> None:
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))
    monkeypatch.setattr(tempfile, "mkstemp", erofs)
    with pytest.raises(ConfigError, match=r"cannot write in the folder .*Read-only file system"):
        check_output_file(tmp_path / "x.csv")
    with pytest.raises(ConfigError, match="Read-only file system"):
        check_output_dir(tmp_path / "new")
    assert list(tmp_path.iterdir()) == []


def test_good_locations_pass_and_leave_nothing(tmp_path: Path) -> None:
    (tmp_path / "old.csv").write_text("replaced later\n")
    assert check_output_file(tmp_path / "old.csv") == tmp_path / "old.csv"
    assert check_output_file(tmp_path / "new.csv") == tmp_path / "new.csv"
    assert check_output_dir(tmp_path) == tmp_path
    assert check_output_dir(tmp_path / "new") == tmp_path / "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]


def test_an_os_error_while_writing_is_one_line(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    def full(*_a: object, **_k: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "demo"))
    monkeypatch.setattr("mavpost.demo.run_demo", full)
    code, _, err = run("demo", "-o", str(tmp_path / "demo"))
    assert code == 74 and "internal error" not in err
    assert err.strip() == (f"mavpost: error: {tmp_path / 'demo'}: No space left on device; "
                           "check the path, its permissions and the free space")


# --- runs that give no answer, and inputs that do not belong together ----------------------


def test_no_position_at_all_exits_non_zero_and_writes_nothing(tmp_path: Path) -> None:
    geonet = shared_data("rtklib_geonet_0759_3040")
    out = tmp_path / "x.csv"
    code, _, err = run("process", "log", str(geonet / "30400920.05o"),
                       str(geonet / "30400920.05n"), "--filter", "spp", "--elev-mask", "89",
                       "-o", str(out))
    assert code == 3, err
    line = err.strip()
    assert len(line.splitlines()) == 1
    assert "no position at any of the 120 epochs" in line and "too few satellites" in line
    assert "89° elevation mask" in line and "lower --elev-mask" in line
    assert list(tmp_path.iterdir()) == []


def test_observations_of_two_receivers_are_refused_unless_asked(tmp_path: Path) -> None:
    nya1 = shared_data("igs_nya1_2024124/NYA100NOR_S_20241240000_01D_30S_MO.crx.gz")
    out = tmp_path / "mixed.csv"
    code, _, err = run("process", "log", OBS, str(nya1), NAV, "--filter", "spp",
                       "-o", str(out))
    assert code == 3, err
    line = err.strip()
    assert len(line.splitlines()) == 1 and "different receivers" in line
    assert "flight.obs" in line and nya1.name in line and "--mixed-receivers" in line
    assert not out.exists()


# --- progress: on stderr, only when asked or on a terminal ----------------------------------


def test_process_log_progress_is_on_stderr_only(tmp_path: Path) -> None:
    geonet = shared_data("rtklib_geonet_0759_3040")
    args = ("process", "log", str(geonet / "30400920.05o"), str(geonet / "30400920.05n"),
            "--filter", "spp")
    code, quiet_out, quiet_err = run(*args, "-o", str(tmp_path / "a.csv"))
    assert code == 0 and quiet_err == ""  # not a terminal: no progress
    code, out, err = run(*args, "-o", str(tmp_path / "b.csv"), "--progress")
    assert code == 0, err
    assert out == quiet_out.replace("a.csv", "b.csv").replace("a.json", "b.json")
    assert "process log: 3/3" in err and "positions and velocities of 120 epochs" in err


def test_demo_progress_says_the_first_run_compiles(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from mavpost.demo import DemoResult

    def fake(outdir: Path, *, progress: object = None, estimators: object = ()) -> DemoResult:
        assert callable(progress)
        progress("comparing")
        return DemoResult(Path(outdir), (), Path(outdir) / "report.html", None, (), "table 1")
    monkeypatch.setattr("mavpost.demo.run_demo", fake)
    code, out, err = run("demo", "-o", str(tmp_path / "d"), "--progress")
    assert code == 0 and "table 1" in out
    assert "the first run on this machine also compiles" in err and "comparing" in err
    code, out, err = run("demo", "-o", str(tmp_path / "d"))
    assert code == 0 and err == ""


def test_library_writers_refuse_a_folder_in_one_line(tmp_path: Path) -> None:
    from mavpost.fileio import atomic_output

    for bad in (tmp_path, Path(".")):
        with pytest.raises(ConfigError, match="names a folder"), atomic_output(bad):
            pass


def test_a_bad_output_is_refused_before_loading_the_numerical_libraries() -> None:
    """The check comes first: it costs the start-up, not the imports of the work."""
    import subprocess
    import sys

    code = ("import sys\nfrom mavpost.cli.main import cli\n"
            "try:\n    cli.main(sys.argv[1:], prog_name='mavpost')\n"
            "except SystemExit as e:\n    print(e.code, 'pandas' in sys.modules, "
            "'numpy' in sys.modules)\n")
    p = subprocess.run([sys.executable, "-c", code, "process", "log", OBS, NAV, "--filter",
                        "spp", "-o", "/nonexistent_dir/out.csv"],
                       capture_output=True, text=True, check=False, timeout=120)
    assert p.stdout.split() == ["2", "False", "False"], p.stdout + p.stderr
    assert "does not exist" in p.stderr
