"""`mavpost demo` from a fresh install: wall and CPU time, peak memory, machine load.

Makes a virtual environment in a temporary folder (or uses ``--venv``), installs this
checkout into it with pip (``pip install ROOT``: the registry's wheels, no editable
install), and runs ``mavpost demo OUT`` there, outside the checkout, with PYTHONPATH
unset, so nothing but the installed package runs.  The first demo of a fresh install also
compiles mavpost's numerical code (numba caches it in the install).  Wall time depends on
the machine's load (printed before and after); the CPU time of the demo process is the
time a quiet machine of this type would take, near enough, since the demo runs on one core.

Run from the repository root: ``python benchmarks/bench_demo_fresh.py [--venv DIR] [--write]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
import venv
from pathlib import Path
from typing import Any

from _common import machine, write_section

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- demo-fresh:start -->", "<!-- demo-fresh:end -->"


def run(venv_dir: Path | None, work: Path) -> dict[str, Any]:
    """Install (unless ``venv_dir`` holds an install already) and time the demo."""
    out: dict[str, Any] = {}
    if venv_dir is None:
        venv_dir = work / "venv"
        t0 = time.perf_counter()
        venv.create(venv_dir, with_pip=True)
        subprocess.run([str(venv_dir / "bin" / "pip"), "install", "-q", str(ROOT)], check=True)
        out["install_s"] = time.perf_counter() - t0
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out["load_before"] = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.run([str(venv_dir / "bin" / "mavpost"), "demo", str(work / "out"),
                           "--no-progress"], cwd=work, env=env, check=True,
                          capture_output=True, text=True)
    out["demo_wall_s"] = time.perf_counter() - t0
    out["load_after"] = os.getloadavg()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out["demo_cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    out["peak_rss_mib"] = after.ru_maxrss / 1024.0
    out["table"] = "\n".join(ln for ln in proc.stdout.splitlines()
                             if not ln.startswith("wrote "))
    return out


def section(r: dict[str, Any], reused: bool) -> str:
    lb, la = r["load_before"], r["load_after"]
    lines = [
        START,
        "## `mavpost demo` from a fresh install (`benchmarks/bench_demo_fresh.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_demo_fresh.py --write`"
        + (" (an install made before, `--venv`)" if reused else "") + ".",
        "",
        (f"Install (venv + pip): {r['install_s']:.0f} s.  " if "install_s" in r else "")
        + f"Demo (tdcp17, tdcp20, smoother, comparison, report): {r['demo_wall_s']:.0f} s "
        f"wall, {r['demo_cpu_s']:.0f} s CPU, peak memory {r['peak_rss_mib']:.0f} MiB; load "
        f"average {lb[0]:.1f} before, {la[0]:.1f} after (2 cores shared with other work: "
        "the wall time is that load's, the CPU time what a quiet machine takes).",
        "",
        "```",
        r["table"],
        "```",
        END,
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", type=Path, default=None,
                    help="a virtual environment with mavpost installed (default: make one)")
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mavpost-fresh-") as d:
        r = run(args.venv, Path(d))
    text = section(r, args.venv is not None)
    print(text)
    if args.write:
        write_section(START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
