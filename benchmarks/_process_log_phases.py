"""Driver of ``bench_process_log.py --phases``: one ``mavpost process log`` of the sample
flight in this process, with the wall and CPU seconds of its phases, printed as one
JSON line (run it with the checkout to measure first on ``PYTHONPATH``).

The phases are the library functions the command calls, timed by wrapping them where
the command looks them up (module attributes); a phase missing from a checkout is left
out.  The compiled-code start-up (numba's target and the first cached kernel, about a
second, paid by whichever phase first calls compiled code) is its own phase, taken
before the command by calling one small cached kernel.

    PYTHONPATH=CHECKOUT python benchmarks/_process_log_phases.py OUT.csv INPUT...
"""

from __future__ import annotations

import functools
import json
import resource
import sys
import time
from typing import Any

T0_WALL, T0_CPU = time.perf_counter(), time.process_time()
PHASES: dict[str, list[float]] = {}


def _cpu() -> float:
    return time.process_time()


def wrap(module: Any, name: str, label: str) -> None:
    """Time every call of ``module.name`` under ``label`` (nothing when it is absent)."""
    f = getattr(module, name, None)
    if f is None:
        return

    @functools.wraps(f)
    def timed(*args: Any, **kwargs: Any) -> Any:
        w, c = time.perf_counter(), _cpu()
        try:
            return f(*args, **kwargs)
        finally:
            acc = PHASES.setdefault(label, [0.0, 0.0])
            acc[0] += time.perf_counter() - w
            acc[1] += _cpu() - c

    setattr(module, name, timed)


def main() -> None:
    out, inputs = sys.argv[1], sys.argv[2:]
    import mavpost.cli.main as cli
    import mavpost.formats.mcap as mcap
    import mavpost.formats.registry
    import mavpost.formats.rinex_nav as rnav
    import mavpost.formats.rinex_obs as robs
    import mavpost.fusion.filter as flt
    import mavpost.fusion.output as output

    PHASES["start-up and imports"] = [time.perf_counter() - T0_WALL, _cpu() - T0_CPU]
    from mavpost.formats.csvtext import _ndigits

    w, c = time.perf_counter(), _cpu()
    _ndigits(5)
    PHASES["compiled-code start-up (numba target, first cached kernel)"] = [
        time.perf_counter() - w, _cpu() - c]
    wrap(mcap, "read_mcap", "read: MCAP")
    wrap(robs, "read_obs", "read: RINEX observations")
    wrap(rnav, "read_nav", "read: RINEX navigation")
    wrap(mavpost.formats.registry, "open_log", "read: total")
    wrap(flt, "spp_log", "filter: SPP of every epoch")
    wrap(flt, "velocity_tdcp", "filter: GNSS velocity for the alignment")
    wrap(flt, "prepare_gnss", "filter: GNSS table (slips, clock jumps, corrections)")
    wrap(flt, "run_aided_epochs", "filter: compiled epoch loop")
    wrap(flt, "run_filter", "filter: total")
    wrap(output, "write_result", "writing (solution and measurement CSV)")
    sys.argv = ["mavpost", "process", "log", *inputs, "-o", out, "--no-progress"]
    try:
        cli.main()
    except SystemExit as err:
        if err.code not in (0, None):
            raise
    ru = resource.getrusage(resource.RUSAGE_SELF)
    PHASES["whole process"] = [time.perf_counter() - T0_WALL, ru.ru_utime + ru.ru_stime]
    print(json.dumps(PHASES))


if __name__ == "__main__":
    main()
