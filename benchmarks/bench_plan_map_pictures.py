"""Render the maps the planning replay builds from real planar laser logs to PNG, to compare
them by eye with the pictures in the data folders (walls, corridors, rooms).

    python benchmarks/bench_plan_map_pictures.py OUT_DIR [LOG ...]

Default logs: the CARMEN Intel and Freiburg 079 logs in the shared data.  Each map is the
evidence grid of every scan (the ground preset: 0.1 m cells) from the poses logged with the
scans, drawn as the occupied cells (black) with the robot's track (grey), x to the right.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from mavpost.formats.registry import open_log
from mavpost.planning.grid import EvidenceGrid, GridSpec
from mavpost.planning.scans import scan_beams
from mavpost.reports.planning import occupancy_figure

DATA = Path("/work/shared/data/laser")
DEFAULT = [DATA / "carmen-intel-corrected/intel-corrected.log.gz",
           DATA / "carmen-fr079-corrected/freiburg-079-corrected.log.gz"]


def build(path: Path, cell_m: float = 0.1) -> tuple[EvidenceGrid, np.ndarray]:
    """The evidence grid of every scan of a planar log, and the track."""
    b = scan_beams(open_log([path]))
    pts = [b.hit_points(k)[0][b.hit_points(k)[1]] for k in range(len(b))]
    allp = np.vstack([p for p in pts if len(p)] + [b.pos_m])
    g = EvidenceGrid(GridSpec.covering(allp.min(axis=0) - 1, allp.max(axis=0) + 1, cell_m),
                     shadow_m=0.3)
    for k in range(len(b)):
        g.integrate(np.broadcast_to(b.origin_m[k], b.dir_m[k].shape), b.dir_m[k], b.range_m[k],
                    b.max_range_m)
    return g, b.pos_m


def main() -> int:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    logs = [Path(p) for p in sys.argv[2:]] or DEFAULT
    for p in logs:
        g, track = build(p)
        fig = occupancy_figure(g.occupied(), g.spec, track_m=track, title=p.name, size_in=12)
        dst = out / (p.name.split(".")[0] + "-map.png")
        fig.savefig(dst, dpi=110)
        print(dst, g.spec.nx, g.spec.ny, int(g.occupied().sum()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
