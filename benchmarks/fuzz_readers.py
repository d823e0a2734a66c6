"""Fuzz run: many more damaged files per reader than the test suite tries.

The same seeds and contract as ``tests/unit/formats/test_fuzz.py``
(``tests/unit/formats/fuzz_cases.py``): every mutation (cut at a random byte, 1–8 bits
flipped, up to 600 bytes of garbage appended) must give a FlightLog or a FormatError that
names the file and a place in it.  Prints per format how many cases ran, how many read,
how many were refused, and every broken contract (exit status 1 if any).

Usage (from the repository root)::

    python benchmarks/fuzz_readers.py [--cases 2000] [--seed 1] [--only ulog,rosbag20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.unit.formats.fuzz_cases import MUTATIONS, build_cases, check


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--cases", type=int, default=2000, help="cases per format")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated seed names")
    ap.add_argument("--write", action="store_true", help="write the section of RESULTS.md")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    rng = np.random.default_rng(args.seed)
    broken = 0
    report: list[str] = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        cases = build_cases(tmp)
        only = set(filter(None, args.only.split(",")))
        kinds = list(MUTATIONS.items())
        for c in cases:
            if only and c.name not in only:
                continue
            t0 = time.perf_counter()
            res = {"ok": 0, "error": 0}
            fails: list[str] = []
            for k in range(args.cases):
                _, mutate = kinds[k % len(kinds)]
                try:
                    res[check(c, mutate(c.data, rng), tmp / f"f_{c.name}")] += 1
                except AssertionError as err:
                    fails.append(str(err))
            broken += len(fails)
            dt = time.perf_counter() - t0
            print(f"{c.name:14s} {args.cases} cases: {res['ok']} read, {res['error']} refused, "
                  f"{len(fails)} broken ({dt:.1f} s)")
            report.append(f"| {c.name} | {len(c.data)} | {args.cases} | {res['ok']} | "
                          f"{res['error']} | {len(fails)} |")
            for f in sorted(set(fails))[:10]:
                print("   ", f[:300])
    if args.write:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _common import machine, write_section

        start, end = "<!-- formats-fuzz:start -->", "<!-- formats-fuzz:end -->"
        write_section(start, end, "\n".join([
            start, "## Log readers fuzzed (`benchmarks/fuzz_readers.py`)", "",
            f"Machine: {machine()}. Seed {args.seed}; mutations in turn: cut at a random "
            "byte, 1–8 bits flipped, up to 600 random bytes appended. *read*: a FlightLog "
            "came back (a cut file reads to its last complete record, with a warning); "
            "*refused*: a FormatError naming the file and a place; *broken*: anything else.",
            "", "| seed file | bytes | cases | read | refused | broken |",
            "|---|---|---|---|---|---|", *report, "",
            f"Command: `python benchmarks/fuzz_readers.py --cases {args.cases} --seed "
            f"{args.seed} --write`", end]))
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
