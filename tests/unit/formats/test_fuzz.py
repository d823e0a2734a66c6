"""Every reader against damaged copies of a valid file (hypothesis): cut at any byte, bits
flipped anywhere, garbage appended.  The contract (fuzz_cases.check): a FlightLog, or a
FormatError naming the file and a place in it — no other exception.  About 200 cases a
format here; ``benchmarks/fuzz_readers.py`` runs many more."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.unit.formats.fuzz_cases import Case, build_cases, check

EXAMPLES = {"truncate": 70, "flip": 70, "append": 60}  # 200 a format


@pytest.fixture(scope="module")
def cases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Case]:
    return {c.name: c for c in build_cases(tmp_path_factory.mktemp("seeds"))}


NAMES = ["mcap", "solution_csv", "ubx_rawx", "ubx_pvat", "rtklib_pos", "ulog", "dataflash",
         "rosbag12", "rosbag20", "rinex_obs2", "rinex_obs2_gz", "rinex_nav2", "imu_csv",
         "novatel", "dataflash_raw", "ubx_esf", "rinex_nav2_gz"]


def _case(cases: dict[str, Case], name: str) -> Case:
    if name not in cases:
        pytest.skip(f"the shared data for the {name} seed are not here")
    return cases[name]


def _settings(kind: str) -> settings:
    return settings(max_examples=EXAMPLES[kind], deadline=None, derandomize=True,
                    database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


@pytest.mark.parametrize("name", NAMES)
def test_seed_reads(cases: dict[str, Case], name: str, tmp_path: Path) -> None:
    c = _case(cases, name)
    assert check(c, c.data, tmp_path / "seed") == "ok"


@pytest.mark.parametrize("name", NAMES)
def test_truncated(cases: dict[str, Case], name: str, tmp_path: Path) -> None:
    c = _case(cases, name)

    @_settings("truncate")
    @given(st.integers(0, len(c.data) - 1))
    def run(cut: int) -> None:
        check(c, c.data[:cut], tmp_path / "f")

    run()


@pytest.mark.parametrize("name", NAMES)
def test_flipped(cases: dict[str, Case], name: str, tmp_path: Path) -> None:
    c = _case(cases, name)

    @_settings("flip")
    @given(st.lists(st.tuples(st.integers(0, len(c.data) - 1), st.integers(0, 7)),
                    min_size=1, max_size=8))
    def run(flips: list[tuple[int, int]]) -> None:
        b = bytearray(c.data)
        for k, bit in flips:
            b[k] ^= 1 << bit
        check(c, bytes(b), tmp_path / "f")

    run()


@pytest.mark.parametrize("name", NAMES)
def test_garbage_appended(cases: dict[str, Case], name: str, tmp_path: Path) -> None:
    c = _case(cases, name)

    @_settings("append")
    @given(st.binary(min_size=1, max_size=600))
    def run(tail: bytes) -> None:
        check(c, c.data + tail, tmp_path / "f")

    run()


def test_the_contract_catches_a_foreign_exception(tmp_path: Path) -> None:
    # the check must fail for a reader that lets another exception out
    def boom(path: Path) -> object:
        raise KeyError("x")

    c = Case("boom", "mcap", b"x", {}, {})
    object.__setattr__(c, "read", boom)
    with pytest.raises(AssertionError, match="KeyError escaped"):
        check(c, b"x", tmp_path / "b")
    assert np.isfinite(len(EXAMPLES))
