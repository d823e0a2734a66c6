"""The whole ``mavpost process log`` of the sample flight, in fresh processes, against a peer.

Times the command a user runs, reading and writing included::

    mavpost process log sample_data/flight.mcap sample_data/flight.obs sample_data/flight.nav \\
        -o OUT.csv            (and -o OUT.mcap)

each run a fresh ``python -m mavpost`` process (``--no-progress``) started in a checkout
exported with ``git archive`` (A: ``--a``, default HEAD, i.e. the committed code; B: the
peer, ``--peer``, default commit dd2b661) into ``$TMPDIR/mavpost-bench-<commit>`` and
kept there for the next invocation.  Per run: wall time, CPU time (user + system, from
``os.wait4``), the peak resident size, and the load average before and after (the
machine is shared: the ratio A/B of runs taken in turn is the figure to trust, and the
CPU seconds before the wall clock).

Each export is byte-compiled (``python -m compileall``), as ``pip install`` does: with
``PYTHONDONTWRITEBYTECODE`` set (as in some shells) Python would otherwise compile
every mavpost module from source in every run, about 1 s that an installed mavpost
never pays (``--no-bytecode`` measures that way).
Compiled kernels (numba) are cached on disk, in each export's ``__pycache__``.  Before the
timed runs each command runs once to fill its cache; when that cache was empty (a new
export: what a fresh install's first run costs, compiling included) that run is reported.
``--cold`` adds one run of each with a new, empty cache (``NUMBA_CACHE_DIR``).  A also
runs ``mavpost --help`` (start-up).  The solution and measurement CSV of A and B are
compared byte for byte (the speed work must not change a number).

    python benchmarks/bench_process_log.py [--write] [--runs 3] [--cold] [--a REV]
        [--peer REV] [--no-mcap] [--no-bytecode]

``--phases``: instead, where the time of the command goes: the driver
``benchmarks/_process_log_phases.py`` runs the command in a fresh process of A and of B
in turn (``--runs`` each) and times its phases (start-up and imports, compiled-code
start-up, each reader, the filter's SPP, GNSS velocity, GNSS table and compiled epoch
loop, the writing); medians of CPU and wall seconds (its own section).

``--writers``: instead, in this process, the filter's result of the sample flight written
both ways — the two CSV files by pandas ``to_csv`` (what mavpost used before) and by
:mod:`mavpost.formats.csvtext`, best of 3 each in turn, CPU seconds, bytes compared —
and the MCAP solution file once (its own section).
"""

from __future__ import annotations

import argparse
import filecmp
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from benchmarks._common import machine, write_section

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ["sample_data/flight.mcap", "sample_data/flight.obs", "sample_data/flight.nav"]
START, END = "<!-- process-log-speed:start -->", "<!-- process-log-speed:end -->"
W_START, W_END = "<!-- process-log-writers:start -->", "<!-- process-log-writers:end -->"
P_START, P_END = "<!-- process-log-phases:start -->", "<!-- process-log-phases:end -->"


def phases(a: str, peer: str, runs: int, write: bool) -> None:
    """The phases of the command in A and B (fresh processes in turn), as a table."""
    import json

    work = Path(tempfile.mkdtemp(prefix="mavpost-bench-phases-"))
    driver = ROOT / "benchmarks" / "_process_log_phases.py"
    got: dict[str, list[dict[str, list[float]]]] = {"A": [], "B": []}
    loads: list[float] = []
    try:
        (code_a, sha_a), (code_b, sha_b) = export(a), export(peer)
        for code in (code_a, code_b):  # fill the compile caches
            run([sys.executable, str(driver), str(work / "x.csv"), *[str(ROOT / p)
                                                                    for p in INPUTS]], code)
        for _ in range(runs):
            for who, code in (("A", code_a), ("B", code_b)):
                env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
                env["PYTHONPATH"] = str(code)
                loads.append(os.getloadavg()[0])
                out = subprocess.run([sys.executable, str(driver), str(work / f"{who}.csv"),
                                      *[str(ROOT / p) for p in INPUTS]], cwd=code, env=env,
                                     check=True, capture_output=True, text=True).stdout
                got[who].append(json.loads(out.strip().splitlines()[-1]))
                loads.append(os.getloadavg()[0])
    finally:
        shutil.rmtree(work, ignore_errors=True)
    names = list(got["A"][0])
    names += [n for n in got["B"][0] if n not in names]

    def med(who: str, name: str, i: int) -> str:
        xs = [r[name][i] for r in got[who] if name in r]
        return f"{median(xs):.2f}" if xs else "—"

    lines = [P_START, "## Where the time of `process log` goes "
             "(`benchmarks/bench_process_log.py --phases`)", "",
             f"Machine: {machine()}; load average {min(loads):.1f}–{max(loads):.1f} during "
             "the runs.  ",
             f"One `mavpost process log` of the sample flight (`-o OUT.csv`) in a fresh "
             f"process, A = commit {sha_a}, B = commit {sha_b}, {runs} runs each in turn, "
             "medians.  The phases are the library functions the command calls "
             "(`benchmarks/_process_log_phases.py`); the totals of reading and of "
             "the filter hold the lines above them.  Under load the wall seconds stretch; "
             "the CPU seconds are the figure to read.  ",
             f"Re-run: `python benchmarks/bench_process_log.py --phases --runs {runs} "
             "--write`.", "",
             "| phase | A CPU s | B CPU s | A wall s | B wall s |", "|---|---|---|---|---|"]
    for name in names:
        lines.append(f"| {name} | {med('A', name, 1)} | {med('B', name, 1)} | "
                     f"{med('A', name, 0)} | {med('B', name, 0)} |")
    lines.append(P_END)
    text = "\n".join(lines)
    print(text)
    if write:
        write_section(P_START, P_END, text)


def writers(write: bool) -> None:
    """The CSV writers compared in one process on the sample flight's filter result."""
    from mavpost.formats.registry import open_log
    from mavpost.fusion.config import load_config
    from mavpost.fusion.filter import run_filter
    from mavpost.fusion.output import write_result

    log = open_log([ROOT / p for p in INPUTS])
    res = run_filter(log, load_config("tdcp20", log.meta.sensor_specs, None), [])
    work = Path(tempfile.mkdtemp(prefix="mavpost-bench-writers-"))
    cpu: dict[str, list[float]] = {"pandas": [], "csvtext": []}
    load0 = os.getloadavg()[0]
    try:
        write_result(work / "new.csv", res)  # compiles once (cached)
        for _ in range(3):
            c0 = time.process_time()
            write_result(work / "new.csv", res)
            cpu["csvtext"].append(time.process_time() - c0)
            c0 = time.process_time()
            _pandas_write(work / "old.csv", res)
            cpu["pandas"].append(time.process_time() - c0)
        same = all(filecmp.cmp(work / f"new{x}", work / f"old{x}", shallow=False)
                   for x in (".csv", ".measurements.csv"))
        c0 = time.process_time()
        write_result(work / "new.mcap", res)
        mcap_cpu = time.process_time() - c0
        sizes = {x: (work / f"new{x}").stat().st_size / 1e6 for x in (".csv", ".mcap")}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    n = len(res.solution.table)
    text = "\n".join([
        W_START, "## Writing the filter's result (`benchmarks/bench_process_log.py --writers`)",
        "", f"Machine: {machine()}; load average {load0:.1f} at the start.  ",
        f"The sample flight's tdcp20 result ({n} solution rows, "
        f"{len(res.measurements)} measurement records), in one process, CPU seconds, best "
        "of 3 taken in turn:", "",
        "| writing | CPU s |", "|---|---|",
        f"| solution CSV + measurements CSV, pandas `to_csv` (before) | "
        f"{min(cpu['pandas']):.2f} |",
        f"| the same files, `mavpost.formats.csvtext` (now) | {min(cpu['csvtext']):.2f} |",
        f"| solution MCAP + measurements CSV, now (1 run) | {mcap_cpu:.2f} |", "",
        f"Ratio now / before: {min(cpu['csvtext']) / min(cpu['pandas']):.2f}.  Files "
        f"byte-identical to pandas': {'yes' if same else 'NO'}.  Sizes: CSV "
        f"{sizes['.csv']:.1f} MB, MCAP {sizes['.mcap']:.1f} MB.", W_END])
    print(text)
    if write:
        write_section(W_START, W_END, text)


def _pandas_write(path: Path, res: object) -> None:
    """The solution and measurement CSVs as mavpost wrote them with pandas before."""
    import pandas as pd

    from mavpost.formats.solution_csv import csv_columns
    from mavpost.fusion.output import measurements_path

    res.measurements.to_csv(measurements_path(path), index=False,  # type: ignore[attr-defined]
                            na_rep="nan", lineterminator="\n")
    pd.DataFrame(csv_columns(res.solution)).to_csv(  # type: ignore[attr-defined]
        path, index=False, na_rep="nan", lineterminator="\n")


@dataclass(frozen=True)
class Run:
    """One process: wall and CPU seconds, peak resident MiB, load averages, exit code."""

    wall_s: float
    cpu_s: float
    peak_mib: float
    load_before: float
    load_after: float
    rc: int


def run(argv: list[str], code: Path, cache: Path | None = None) -> Run:
    """``argv`` in a fresh process started in ``code`` with ``PYTHONPATH=code``, its
    numba cache at ``cache`` (None: the checkout's own ``__pycache__``)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(code)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=code, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        sys.stderr.write(err.decode(errors="replace"))
    return Run(wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, load0,
               os.getloadavg()[0], proc.returncode)


def command(out: Path) -> list[str]:
    return [sys.executable, "-m", "mavpost", "process", "log",
            *[str(ROOT / p) for p in INPUTS], "-o", str(out), "--no-progress"]


def export(rev: str, bytecode: bool = True) -> tuple[Path, str]:
    """The package tree of commit ``rev`` in ``$TMPDIR/mavpost-bench-<commit>``
    (``git archive``; reused when there), byte-compiled unless ``bytecode`` is False
    (then any bytecode there is removed), and the short commit."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev], check=True,
                         capture_output=True, text=True).stdout.strip()
    dest = Path(tempfile.gettempdir()) / f"mavpost-bench-{sha}"
    if not (dest / "mavpost" / "__init__.py").is_file():
        part = Path(tempfile.mkdtemp(prefix=f"mavpost-bench-{sha}-"))
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", sha, "mavpost"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(part)], input=archive, check=True)
        shutil.rmtree(dest, ignore_errors=True)
        part.rename(dest)
    if bytecode:
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(dest / "mavpost")],
                       check=True, env={k: v for k, v in os.environ.items()
                                        if k != "PYTHONDONTWRITEBYTECODE"})
    else:
        for pyc in dest.glob("mavpost/**/__pycache__/*.pyc"):
            pyc.unlink()
    return dest, sha


def cache_is_empty(code: Path) -> bool:
    """True when no compiled kernel is cached in the checkout yet."""
    return not any(code.glob("mavpost/**/__pycache__/*.nbi"))


def median(xs: list[float]) -> float:
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def fmt(runs: list[Run]) -> str:
    """'median (min–max)' of wall, CPU, peak and the load range."""
    w = [r.wall_s for r in runs]
    c = [r.cpu_s for r in runs]
    loads = [x for r in runs for x in (r.load_before, r.load_after)]
    return (f"{median(w):.1f} ({min(w):.1f}–{max(w):.1f}) | {median(c):.1f} "
            f"({min(c):.1f}–{max(c):.1f}) | {max(r.peak_mib for r in runs):.0f} | "
            f"{min(loads):.1f}–{max(loads):.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--write", action="store_true", help="write the RESULTS.md section")
    ap.add_argument("--runs", type=int, default=3, help="warm runs of each command")
    ap.add_argument("--cold", action="store_true",
                    help="also one run of each with a new, empty compile cache")
    ap.add_argument("--a", default="HEAD", help="git revision of A (default HEAD)")
    ap.add_argument("--peer", default="dd2b661", help="git revision of the peer (B)")
    ap.add_argument("--no-mcap", action="store_true", help="skip the -o OUT.mcap runs")
    ap.add_argument("--no-bytecode", action="store_true",
                    help="run the exports without byte-compiled modules (every run compiles "
                         "mavpost's sources, as with PYTHONDONTWRITEBYTECODE set)")
    ap.add_argument("--writers", action="store_true",
                    help="only the in-process comparison of the writers (its own section)")
    ap.add_argument("--phases", action="store_true",
                    help="only the phases of the command in A and B (its own section)")
    args = ap.parse_args()
    if args.writers:
        writers(args.write)
        return
    if args.phases:
        phases(args.a, args.peer, args.runs, args.write)
        return

    work = Path(tempfile.mkdtemp(prefix="mavpost-bench-process-"))
    try:
        bytecode = not args.no_bytecode
        if not bytecode:  # the runs must not write the bytecode either
            os.environ["PYTHONDONTWRITEBYTECODE"] = "1"
        (code_a, sha_a), (code_b, sha_b) = (export(args.a, bytecode),
                                            export(args.peer, bytecode))
        a_name, peer_name = f"commit {sha_a}", f"commit {sha_b}"
        codes = (("A", code_a), ("B", code_b))
        kinds = ["csv"] if args.no_mcap else ["csv", "mcap"]
        cold: dict[tuple[str, str], Run] = {}
        warm: dict[tuple[str, str], list[Run]] = {}
        for who, code in codes:
            if args.cold:
                cold[(who, "new cache")] = r = run(command(work / f"{who}.csv"), code,
                                                   work / f"numba-{who}")
                print(f"new empty cache {who}: {r}", flush=True)
            empty = cache_is_empty(code)
            r = run(command(work / f"{who}.csv"), code)  # fills the checkout's cache
            if empty:
                cold[(who, "first run")] = r
            print(f"first run {who} (cache {'empty' if empty else 'filled'}): {r}",
                  flush=True)
        for kind in kinds:
            for i in range(args.runs):  # A B A B ...: pairs share the machine's state
                for who, code in codes:
                    r = run(command(work / f"{who}.{kind}"), code)
                    warm.setdefault((who, kind), []).append(r)
                    print(f"warm {who} {kind} {i + 1}: {r}", flush=True)
        helps = [run([sys.executable, "-m", "mavpost", "--help"], code_a) for _ in range(3)]
        same = all(filecmp.cmp(work / f"A{s}", work / f"B{s}", shallow=False)
                   for s in (".csv", ".measurements.csv"))
    finally:
        shutil.rmtree(work, ignore_errors=True)

    cmd = ("mavpost process log sample_data/flight.mcap sample_data/flight.obs "
           "sample_data/flight.nav -o OUT.csv --no-progress")
    lines = [START, "## `process log` of the sample flight, whole command "
             "(`benchmarks/bench_process_log.py`)", "",
             f"Machine: {machine()}.  ",
             f"Command timed: `{cmd}` (default filter tdcp20, reading and writing included; "
             f"also with `-o OUT.mcap`), each run a fresh process.  A = {a_name} (this "
             f"branch), B = the peer, {peer_name}; runs in turn A B A B, each checkout "
             "with its own compile cache, "
             + ("byte-compiled as an installed package is.  " if not args.no_bytecode else
                "NOT byte-compiled (every run compiles the modules' sources).  "),
             f"Re-run: `python benchmarks/bench_process_log.py --write --runs {args.runs}"
             f"{' --cold' if args.cold else ''}{' --no-mcap' if args.no_mcap else ''}"
             f"{' --no-bytecode' if args.no_bytecode else ''}`.", "",
             "| run | wall s median (min–max) | CPU s median (min–max) | peak MiB | "
             "load average |", "|---|---|---|---|---|"]
    for (who, what), r in sorted(cold.items()):
        how = ("a new, empty compile cache" if what == "new cache"
               else "first run of a new export: empty compile cache")
        lines.append(f"| {who} -o OUT.csv, {how} (1 run) | {fmt([r])} |")
    for kind in kinds:
        for who in ("A", "B"):
            lines.append(f"| {who} -o OUT.{kind}, warm cache ({args.runs} runs) | "
                         f"{fmt(warm[(who, kind)])} |")
    lines.append(f"| A `mavpost --help` (3 runs) | {fmt(helps)} |")
    lines.append("")
    for kind in kinds:
        ra = [a.wall_s / b.wall_s for a, b in zip(warm[("A", kind)], warm[("B", kind)],
                                                   strict=True)]
        rc = [a.cpu_s / b.cpu_s for a, b in zip(warm[("A", kind)], warm[("B", kind)],
                                                 strict=True)]
        lines.append(f"A/B, -o OUT.{kind}, pair by pair: wall {median(ra):.2f} "
                     f"({min(ra):.2f}–{max(ra):.2f}), CPU {median(rc):.2f} "
                     f"({min(rc):.2f}–{max(rc):.2f}).  ")
    lines.append(f"Solution and measurement CSV of A and B byte-identical: "
                 f"{'yes' if same else 'NO'}.  Exit codes: "
                 f"{sorted({r.rc for rs in warm.values() for r in rs})}.")
    lines.append(END)
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section(START, END, text)


if __name__ == "__main__":
    main()
