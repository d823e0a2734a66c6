"""Seed files and the contract check for fuzzing every reader (tests and benchmarks).

Each case is a small valid file of one format (a real file's head, or one written by
mavpost); mutations cut it, flip bytes in it or append garbage.  The contract: a reader
returns a FlightLog or raises :class:`~mavpost.errors.FormatError` that names the file
and a place in it — never any other exception.
"""

from __future__ import annotations

import gzip
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavpost.errors import FormatError
from mavpost.formats.registry import READERS, open_file
from mavpost.log import NavSolution
from tests.datapaths import SHARED_DATA


@dataclass(frozen=True)
class Case:
    """A seed file and how to read a mutated copy of it."""

    name: str
    fmt: str
    data: bytes
    sidecars: dict[str, bytes]
    options: dict

    def read(self, path: Path) -> object:
        return open_file(path, self.fmt, self.options or None)


def _head(rel: str, n: int) -> bytes:
    return (SHARED_DATA / rel).read_bytes()[:n]


def build_cases(tmp: Path) -> list[Case]:
    """The seed cases whose shared data are present (written files need none)."""
    from mavpost.formats.imu_csv import mapping_from_dict
    from mavpost.formats.mcap import write_mcap
    from mavpost.formats.solution_csv import write_solution_csv
    from tests.unit.formats.sample_logs import df_raw_gnss_log, full_log

    cases: list[Case] = []
    log, sols = full_log(np.random.default_rng(11), n_imu=40, n_scans=3)
    small = log.replace(reference=None, gnss_obs=None, ephemeris=None, glonass_ephemeris=None)
    cases.append(Case("mcap", "mcap", write_mcap(tmp / "seed.mcap", small,
                                                 {"spp": sols["spp"]}).read_bytes(), {}, {}))
    sol = log.reference.table.iloc[:30]
    cases.append(Case("solution_csv", "solution_csv", write_solution_csv(
        tmp / "seed.csv", NavSolution(sol.reset_index(drop=True), "truth")).read_bytes(), {}, {}))
    real: list[tuple[str, str, str, int]] = [
        ("ubx_rawx", "ubx", "ubx_fixtures/pygpsdata-RXMRAWX.log", 1500),
        ("ubx_pvat", "ubx", "ubx_fixtures/pygpsdata-SF-calibration.log", 1200),
        ("rtklib_pos", "rtklib_pos", "gnss_imu_walk_0827/gnss_1730_sf.pos", 4000),
        ("ulog", "ulog", "px4_ulog_pyulog/sample_log_small.ulg", 30000),
        ("dataflash", "dataflash", "ardupilot_erle_flights/arducopter_218.BIN", 9000),
        ("rosbag12", "rosbag", "laser/rosbag1-hokuyo-scan-tools/laser_scan_sparsifier_demo.bag",
         15000),
    ]
    for name, fmt, rel, n in real:
        if (SHARED_DATA / rel).exists():
            data = _head(rel, n)
            if fmt == "rtklib_pos":  # whole lines: a valid seed (a cut one reads with a warning)
                data = data[:data.rindex(b"\n") + 1]
            cases.append(Case(name, fmt, data, {}, {}))
    obs = SHARED_DATA / "rtklib_geonet_0759_3040/30400920.05o"
    if obs.exists():
        text = _whole_records(obs.read_bytes(), 8000, b" 05  4  2")
        cases.append(Case("rinex_obs2", "rinex", text, {}, {}))
        cases.append(Case("rinex_obs2_gz", "rinex", gzip.compress(text, mtime=0), {}, {}))
    nav = SHARED_DATA / "rtklib_geonet_0759_3040/30400920.05n"
    if nav.exists():
        cases.append(Case("rinex_nav2", "rinex", _whole_records(nav.read_bytes(), 6000, None),
                          {}, {}))
    cases.append(Case("novatel", "novatel", _novatel_seed(), {}, {}))
    cases.append(Case("dataflash_raw", "dataflash", df_raw_gnss_log(), {}, {}))
    esf = SHARED_DATA / "ubx_fixtures/pygpsdata-ESF.log"
    if esf.exists():
        cases.append(Case("ubx_esf", "ubx", esf.read_bytes(), {}, {}))
    if nav.exists():
        cases.append(Case("rinex_nav2_gz", "rinex", gzip.compress(
            _whole_records(nav.read_bytes(), 6000, None), mtime=0), {}, {}))

    walk = SHARED_DATA / "gnss_imu_walk_0827/imu_1730.csv"
    if walk.exists():
        m = mapping_from_dict({"mount_rpy_deg": [180, 0, -90]})
        tag = walk.with_name("imu_1730.csv.tag").read_bytes()
        cases.append(Case("imu_csv", "imu_csv", walk.read_bytes()[:4000],
                          {".tag": tag[:76 + 8 * 40]}, {"imu_csv": {"mapping": m}}))
    husky = SHARED_DATA / "ros1_husky_robot_localization/test1.bag"
    if husky.exists():
        cases.append(Case("rosbag20", "rosbag", _small_ros1_bag(tmp, husky), {}, {}))
    return [c for c in cases if c.fmt in READERS]


def _novatel_seed() -> bytes:
    """INSPVAX and BESTPOS records built from NovAtel's field lists (no real file here)."""
    from mavpost.formats.novatel import crc32

    out = []
    for k in range(12):
        name, fields = ("INSPVAX", ["INS_SOLUTION_GOOD", "INS_RTKFIXED", 51.15, -114.03, 1097.4,
                                    -17.0, 1.5, -0.25, 0.125, 2.5, -1.25, 350.0, 0.02, 0.02,
                                    0.03, 0.01, 0.01, 0.01, 0.02, 0.02, 0.05, "0", 0]) \
            if k % 4 else ("BESTPOS", ["SOL_COMPUTED", "NARROW_INT", 51.15, -114.03, 1097.4,
                                       -17.0, "WGS84", 0.02, 0.02, 0.03, '"TSTR"', 1.0, 0.0,
                                       20, 18, 18, 15, 0, "0", "0", "0"])
        body = (f"{name}A,COM1,0,70.0,FINESTEERING,2121,{142000 + 0.05 * k:.3f},0,0,1;"
                + ",".join(map(str, fields)))
        out.append(f"#{body}*{crc32(body.encode()):08x}")
    return ("\r\n".join(out) + "\r\n").encode()


def _whole_records(data: bytes, size: int, epoch_start: bytes | None) -> bytes:
    """The header and the records of a RINEX file that fit in about ``size`` bytes, cut at
    the start of an epoch line (observations) or of a navigation record (a line that
    starts with a PRN)."""
    end_hdr = data.index(b"END OF HEADER")
    lines = data[:max(size, end_hdr + 200)].split(b"\n")[:-1]
    body0 = data[:end_hdr].count(b"\n") + 1
    for k in range(len(lines) - 1, body0, -1):
        ln = lines[k]
        if (epoch_start is not None and ln.startswith(epoch_start)) or \
                (epoch_start is None and ln[:2].strip().isdigit()):
            return b"\n".join(lines[:k]) + b"\n"
    return b"\n".join(lines) + b"\n"


def _small_ros1_bag(tmp: Path, husky: Path) -> bytes:
    """A small uncompressed ROS 1 bag (2.0) with a few messages of each husky topic."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    from mavpost.formats.rosbag import _walk_v2

    walk = _walk_v2(husky, husky.read_bytes())
    store = get_typestore(Stores.ROS1_NOETIC)
    out = tmp / "small.bag"
    if out.exists():
        out.unlink()
    with Writer(out) as w:
        w.chunk_threshold = 4000  # several chunks in a small file
        for name, tp in walk.topics.items():
            conn = w.add_connection(name, tp.msgtype, typestore=store)
            for t, raw in list(zip(tp.stamps_ns, tp.raws, strict=True))[:12]:
                w.write(conn, t, raw)
    return out.read_bytes()


def check(case: Case, data: bytes, path: Path) -> str:
    """Write ``data`` as the case's file, read it; ``"ok"`` or ``"error"`` — or raise
    AssertionError when the contract is broken."""
    path.write_bytes(data)
    for suffix, side in case.sidecars.items():
        path.with_name(path.name + suffix).write_bytes(side)
    try:
        case.read(path)
    except FormatError as err:
        assert err.path == str(path), f"{case.name}: error names {err.path}, not the file"
        assert err.where, f"{case.name}: error gives no place in the file: {err}"
        assert "\n" not in str(err), f"{case.name}: the message is not one line: {err!r}"
        return "error"
    except Exception as err:
        raise AssertionError(f"{case.name}: {type(err).__name__} escaped: {err}") from err
    return "ok"


Mutation = Callable[[bytes, np.random.Generator], bytes]


def truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(rng.integers(0, len(data)))]


def flip(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 9))):
        k = int(rng.integers(0, len(b)))
        b[k] ^= 1 << int(rng.integers(0, 8))
    return bytes(b)


def append_garbage(data: bytes, rng: np.random.Generator) -> bytes:
    return data + rng.integers(0, 256, int(rng.integers(1, 600)), dtype=np.uint8).tobytes()


MUTATIONS: dict[str, Mutation] = {"truncate": truncate, "flip": flip, "append": append_garbage}

