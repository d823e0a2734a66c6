"""Benchmark: mavpost's readers against the plain library's own read of the same file.

For the largest real file of each format in the shared data: mavpost's reader (the whole
FlightLog, units, frames and GPS time done) and the library the reader is built on,
doing only its own read (all messages parsed into its objects or arrays, no mapping):

* PX4 ULog ``sample.ulg`` — ``pyulog.ULog(path)``
* ArduPilot DataFlash ``arducopter_218.BIN`` — pymavlink ``DFReader_binary`` +
  ``recv_msg()`` over every message
* ROS 1 bag ``test1.bag`` — rosbags ``AnyReader`` + ``deserialize`` of every message
* u-blox UBX ``gnss_1730.ubx`` — pyubx2 ``UBXReader`` over every frame
* IMU CSV ``imu_1730.csv`` — ``pandas.read_csv`` of the same lines
* RTKLIB ``gnss_1730_sf.pos`` — ``pandas.read_csv`` (whitespace) of the same lines
* MCAP ``sample_data/flight.mcap`` (no real MCAP is shared; this is mavpost's own sample
  flight) — the ``mcap`` library's reader over every message, undecoded
* ROS 1 laser bag ``laser_scan_matcher_demo.bag`` — (rosbags refuses this bag: mavpost only)

Timing: ``time.perf_counter``, best of ``--repeat`` runs in this process after one
warm-up (imports and numba compilation excluded).  The machine is shared with other
jobs: the ratio column (library time / mavpost time, measured back to back) is the
figure to compare, the absolute times move with the load.

Usage::

    python benchmarks/bench_formats_read.py [--repeat 3] [--write]
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from _common import machine, write_section

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
START, END = "<!-- formats-read:start -->", "<!-- formats-read:end -->"


def _best(fn: Callable[[], object], repeat: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _pyulog(path: Path) -> None:
    from pyulog import ULog

    ULog(str(path))


def _pymavlink(path: Path) -> None:
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path), zero_time_base=False)
    while r.recv_msg() is not None:
        pass


def _rosbags(path: Path) -> None:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        for c, _, raw in r.messages():
            r.deserialize(raw, c.msgtype)


def _pyubx2(path: Path) -> None:
    from pyubx2 import UBXReader

    with path.open("rb") as f:
        for _ in UBXReader(f, protfilter=2, quitonerror=0):
            pass


def _pandas_csv(path: Path) -> None:
    import pandas as pd

    pd.read_csv(path, header=None, skiprows=1, skipfooter=1, engine="python")


def _pandas_pos(path: Path) -> None:
    import pandas as pd

    pd.read_csv(path, comment="%", sep=r"\s+", header=None)


def _mcap(path: Path) -> None:
    from mcap.reader import make_reader

    with path.open("rb") as f:
        for _ in make_reader(f).iter_messages():
            pass


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", action="store_true", help="write the section of RESULTS.md")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    from mavpost.formats.dataflash import read as read_df
    from mavpost.formats.imu_csv import load_mapping, read_imu_csv
    from mavpost.formats.mcap import read as read_mcap
    from mavpost.formats.rosbag import read_bag
    from mavpost.formats.rtklib_pos import read_pos
    from mavpost.formats.ubx import read as read_ubx
    from mavpost.formats.ulog import read as read_ulog

    walk_map = load_mapping(ROOT / "examples" / "walk_0827_imu.toml")
    rows = [
        ("PX4 ULog", "px4_ulog_pyulog/sample.ulg", read_ulog, "pyulog", _pyulog),
        ("ArduPilot DataFlash", "ardupilot_erle_flights/arducopter_218.BIN", read_df,
         "pymavlink recv_msg", _pymavlink),
        ("ROS 1 bag", "ros1_husky_robot_localization/test1.bag", read_bag,
         "rosbags AnyReader + deserialize", _rosbags),
        ("ROS 1 bag (laser, bad index)",
         "laser/rosbag1-hokuyo-scan-tools/laser_scan_matcher_demo.bag", read_bag, "", None),
        ("u-blox UBX", "gnss_imu_walk_0827/gnss_1730.ubx", read_ubx, "pyubx2 UBXReader",
         _pyubx2),
        ("IMU CSV + .tag", "gnss_imu_walk_0827/imu_1730.csv",
         lambda p: read_imu_csv(p, walk_map), "pandas.read_csv", _pandas_csv),
        ("RTKLIB .pos", "gnss_imu_walk_0827/gnss_1730_sf.pos", read_pos,
         "pandas.read_csv", _pandas_pos),
        ("MCAP (sample flight)", str(ROOT / "sample_data" / "flight.mcap"), read_mcap,
         "mcap make_reader", _mcap),
    ]
    lines = []
    for label, rel, ours, lib_name, lib in rows:
        path = DATA / rel
        if not path.exists():
            print(f"{label}: {path} not found, skipped")
            continue
        t_ours = _best(lambda path=path, ours=ours: ours(path), args.repeat)
        t_lib = _best(lambda path=path, lib=lib: lib(path), args.repeat) if lib else None
        mb = path.stat().st_size / 1e6
        ratio = f"{t_lib / t_ours:.1f}×" if t_lib else "—"
        lib_txt = f"{t_lib:.3f} s ({lib_name})" if t_lib else "rosbags refuses the bag"
        line = (f"| {label} | `{Path(rel).name}` {mb:.2f} MB | {t_ours:.3f} s | {lib_txt} | "
                f"{ratio} |")
        print(line)
        lines.append(line)
    text = "\n".join([
        START,
        "## Log readers: mavpost vs the plain library (`benchmarks/bench_formats_read.py`)",
        "",
        f"Machine: {machine()}. Best of {args.repeat} after a warm-up; the machine was shared "
        "with other jobs, so compare the ratio (library ÷ mavpost, back to back), not the "
        "seconds. mavpost's time includes units, frames, GPS time and every table; the "
        "library's is its own parse only.",
        "",
        "| format | file | mavpost | library | library ÷ mavpost |",
        "|---|---|---|---|---|",
        *lines,
        "",
        "The UBX row includes the decoding of the navigation messages (SFRBX) into "
        "ephemerides, which pyubx2's bare parse does not do.  rosbags cannot open the laser "
        "bag (bad index record lengths); mavpost's own record walk reads it.",
        "",
        f"Command: `python benchmarks/bench_formats_read.py --repeat {args.repeat} --write`",
        END,
    ])
    if args.write:
        write_section(START, END, text)


if __name__ == "__main__":
    main()
