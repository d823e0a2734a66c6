"""How soon a bad output location is refused: before the work, at the cost of start-up.

Times, as separate processes (what a user waits for), the best of ``--repeat`` runs of

* ``mavpost --version`` (interpreter and CLI start-up: the peer run),
* ``mavpost process log sample_data/flight.obs sample_data/flight.nav --filter spp
  -o /nonexistent_dir/out.csv`` (refused: the folder does not exist),
* the same with ``-o`` in a scratch folder (the whole run),

and reports the refusal time as a ratio to start-up and to the whole run (the house rule:
ratios against a peer run in the same script, since the machine is shared).

Run from the repository root:  python benchmarks/bench_cli_fail_fast.py [--write]
(--write replaces the "CLI: bad output locations" section of benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine, write_section

START, END = "<!-- cli-fail-fast:start -->", "<!-- cli-fail-fast:end -->"
ROOT = Path(__file__).resolve().parents[1]
SPP = ["process", "log", "sample_data/flight.obs", "sample_data/flight.nav", "--filter", "spp"]


def best_of(args: list[str], repeat: int, expect: int) -> float:
    """Best wall time of ``python -m mavpost ARGS`` over ``repeat`` runs, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "mavpost", *args], cwd=ROOT,
                           capture_output=True, text=True, check=False)
        times.append(time.perf_counter() - t0)
        if p.returncode != expect:
            raise SystemExit(f"{args}: exit {p.returncode}, expected {expect}: {p.stderr}")
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        t_start = best_of(["--version"], a.repeat, 0)
        t_refuse = best_of([*SPP, "-o", "/nonexistent_dir/out.csv"], a.repeat, 2)
        t_full = best_of([*SPP, "-o", str(Path(d) / "spp.csv")], a.repeat, 0)
    lines = [
        f"start-up (`mavpost --version`): {t_start:.2f} s",
        f"refusal of `-o /nonexistent_dir/out.csv`: {t_refuse:.2f} s "
        f"({t_refuse / t_start:.1f}x start-up)",
        f"whole `process log --filter spp` of the sample flight: {t_full:.2f} s "
        f"(refusal / whole run: {t_refuse / t_full:.2f})",
    ]
    print("\n".join(lines))
    if a.write:
        text = "\n".join([
            START,
            "## CLI: bad output locations (`benchmarks/bench_cli_fail_fast.py`)",
            "",
            f"Machine: {machine()}; shared with other jobs, so the ratios matter more "
            f"than the seconds.  Best of {a.repeat} runs, each a new process.",
            "",
            *[f"- {ln}" for ln in lines],
            "",
            "The output location is checked before any input is read and before the "
            "numerical libraries load (a test checks that numpy and pandas are not "
            "imported for it), so a refusal costs about the start-up; before, it came "
            "after the whole run.",
            END,
        ])
        write_section(START, END, text)


if __name__ == "__main__":
    main()
