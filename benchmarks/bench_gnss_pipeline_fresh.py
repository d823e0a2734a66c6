"""Benchmark: read + SPP + TDCP velocity of the NYA1 day in a fresh process (one run).

Prints JSON (imports, read, SPP + TDCP, total; seconds).  To compare two checkouts under
the same machine load, run it alternately with each on ``PYTHONPATH``::

    for i in 1 2 3; do
        PYTHONPATH=/path/to/old python benchmarks/bench_gnss_pipeline_fresh.py
        PYTHONPATH=. python benchmarks/bench_gnss_pipeline_fresh.py
    done
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

t0 = time.perf_counter()
from mavpost.formats.registry import open_log  # noqa: E402
from mavpost.gnss.pipeline import GnssConfig, gnss_solution  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
NYA1 = DATA / "igs_nya1_2024124"


def main() -> None:
    t1 = time.perf_counter()
    log = open_log([NYA1 / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
                    NYA1 / "NYA100NOR_S_20241240000_01D_GN.rnx.gz"])
    t2 = time.perf_counter()
    gnss_solution(log, GnssConfig())
    t3 = time.perf_counter()
    print(json.dumps({"import_s": round(t1 - t0, 2), "read_s": round(t2 - t1, 2),
                      "spp_tdcp_s": round(t3 - t2, 2), "total_s": round(t3 - t0, 2)}))


if __name__ == "__main__":
    main()
