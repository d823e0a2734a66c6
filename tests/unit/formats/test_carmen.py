"""CARMEN logs: geometry rules, skipped lines, errors naming the line, real logs."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from mavpost.errors import FormatError
from mavpost.formats.carmen import guess_geometry, read_carmen
from mavpost.formats.registry import open_log, sniff
from mavpost.planning.grid import EvidenceGrid, GridSpec
from mavpost.planning.scans import beams_from_poses
from tests.datapaths import shared_data


def _flaser(r: list[float], pose: tuple[float, float, float], ts: float) -> str:
    p = " ".join(f"{v:g}" for v in pose)
    return f"FLASER {len(r)} {' '.join(f'{v:g}' for v in r)} {p} {p} {ts:g} host {ts:g}"


def _log(tmp_path: Path, lines: list[str], name: str = "x.log") -> Path:
    p = tmp_path / name
    p.write_text("# message formats defined: PARAM FLASER ODOM\n" + "\n".join(lines) + "\n")
    return p


def test_geometry_rules() -> None:
    deg = np.pi / 180
    assert guess_geometry(181) == pytest.approx((180 * deg, deg))
    assert guess_geometry(180) == pytest.approx((179 * deg, deg))
    assert guess_geometry(361) == pytest.approx((180 * deg, 0.5 * deg))
    assert guess_geometry(360) == pytest.approx((179.5 * deg, 0.5 * deg))
    assert guess_geometry(91) == pytest.approx((np.pi, np.pi / 90))


def test_flaser_read_with_skips_and_no_return(tmp_path: Path) -> None:
    r = [1.0] * 180
    r[10] = 81.83
    lines = ["PARAM robot_frontlaser_offset 0.0 nohost 0", "ODOM 0 0 0 0 0 0 1 h 1", "NEFF 12",
             _flaser(r, (1.0, 2.0, 0.5), 10.0), "SOMETHINGNEW 1 2 3",
             _flaser([2.0] * 179 + [81.83], (1.5, 2.0, 0.5), 11.0)]
    p = _log(tmp_path, lines)
    assert sniff(p) == "carmen"
    log = open_log([p])
    sc = log.laser
    assert sc is not None and sc.ranges_m.shape == (2, 180)
    np.testing.assert_allclose(sc.angles_rad[[0, -1]], np.deg2rad([-89.5, 89.5]))
    assert np.isnan(sc.ranges_m[0, 10]) and np.isnan(sc.ranges_m[1, -1])
    assert sc.max_range_m == pytest.approx(81.83)
    np.testing.assert_allclose(sc.poses, [[1.0, 2.0, 0.5], [1.5, 2.0, 0.5]])
    np.testing.assert_allclose(sc.t_gps_s, [10.0, 11.0])
    assert log.meta.extra["carmen_skipped_lines"] == {"ODOM": 1, "NEFF": 1, "SOMETHINGNEW": 1}
    # the beam at angle 0 (index 89.5 → between 89 and 90) points along the pose's heading
    b = beams_from_poses(sc)
    np.testing.assert_allclose(b.dir_m[0, 0], [np.cos(0.5 - np.deg2rad(89.5)),
                                               np.sin(0.5 - np.deg2rad(89.5))])


def test_overrides_and_line_order_times(tmp_path: Path) -> None:
    lines = [_flaser([1.0] * 90, (0, 0, 0), 0.0), _flaser([1.0] * 90, (1, 0, 0), 0.0)]
    log = read_carmen(_log(tmp_path, lines), fov_rad=np.pi / 2)
    assert log.laser is not None
    np.testing.assert_allclose(log.laser.angles_rad[[0, -1]], [-np.pi / 4, np.pi / 4])
    np.testing.assert_allclose(np.diff(log.laser.t_gps_s), [1.0])
    assert "line order" in log.meta.extra["carmen_times"]


@pytest.mark.parametrize(("bad", "what"), [
    ("FLASER 180 1 2 3", "cut short"),
    ("FLASER 3 1 2 x 0 0 0 0 0 0 1 h 1", "FLASER fields"),
])
def test_bad_lines_name_the_line(tmp_path: Path, bad: str, what: str) -> None:
    p = _log(tmp_path, [_flaser([1.0] * 3, (0, 0, 0), 1.0), bad])
    with pytest.raises(FormatError, match=f"line 3.*{what}"):
        read_carmen(p)


def test_mixed_layouts_refused(tmp_path: Path) -> None:
    p = _log(tmp_path, [_flaser([1.0] * 180, (0, 0, 0), 1.0), _flaser([1.0] * 181, (0, 0, 0), 2.0)])
    with pytest.raises(FormatError, match=r"line 3.*181 beams"):
        read_carmen(p)


def test_gzip_and_robotlaser1(tmp_path: Path) -> None:
    n = 5
    rl = ("ROBOTLASER1 0 -0.5 1.0 0.25 30 0.01 0 5 " + " ".join(["2"] * n) + " 0 "
          "1 2 0.3 1 2 0.3 0 0 0 0 0 7.5 host 7.5")
    p = tmp_path / "r.log.gz"
    with gzip.open(p, "wt") as f:
        f.write(rl + "\n")
    log = open_log([p])
    assert log.laser is not None
    np.testing.assert_allclose(log.laser.angles_rad, -0.5 + 0.25 * np.arange(n))
    np.testing.assert_allclose(log.laser.poses, [[1, 2, 0.3]])
    assert log.laser.max_range_m == 30


def _repeatability(sc: object, step: int, flip: bool = False) -> float:
    """Share of scan end points (every ``step``-th scan) that land in cells hit from at
    least four of those scans: with the right beam geometry and the logged poses the walls
    line up."""
    import dataclasses

    if flip:
        sc = dataclasses.replace(sc, angles_rad=-sc.angles_rad)  # type: ignore
    b = beams_from_poses(sc)  # type: ignore[arg-type]
    spec = GridSpec.covering(b.pos_m.min(0) - 20, b.pos_m.max(0) + 20, 0.1)
    scans_hit = np.zeros((spec.nx, spec.ny), dtype=np.int32)
    pts_all = []
    for k in range(0, len(b), step):
        pts, ok = b.hit_points(k)
        i, j = spec.index(pts[ok])
        inside = (i >= 0) & (i < spec.nx) & (j >= 0) & (j < spec.ny)
        cells = np.unique(np.stack([i[inside], j[inside]], 1), axis=0)
        scans_hit[cells[:, 0], cells[:, 1]] += 1
        pts_all.append(cells)
    cells = np.concatenate(pts_all)
    return float(np.mean(scans_hit[cells[:, 0], cells[:, 1]] >= 4))


@pytest.mark.parametrize(("rel", "step"), [
    ("laser/carmen-intel-corrected/intel-corrected.log.gz", 2),
    ("laser/carmen-fr079-corrected/freiburg-079-corrected.log.gz", 20)])  # ~1 m apart
def test_real_logs_build_consistent_walls(rel: str, step: int) -> None:
    sc = open_log([shared_data(rel)]).laser
    good = _repeatability(sc, step)
    assert good > 0.6
    assert _repeatability(sc, step, flip=True) < 0.3 * good   # a mirrored fan smears walls


def test_real_intel_grid_walls_and_free_space() -> None:
    p = shared_data("laser/carmen-intel-corrected/intel-corrected.log.gz")
    log = open_log([p])
    assert log.laser is not None and log.laser.ranges_m.shape == (910, 180)
    b = beams_from_poses(log.laser)
    g = EvidenceGrid(GridSpec.covering(b.pos_m.min(0) - 10, b.pos_m.max(0) + 10, 0.1))
    for k in range(len(b)):
        g.integrate(np.broadcast_to(b.origin_m[k], b.dir_m[k].shape), b.dir_m[k], b.range_m[k],
                    b.max_range_m)
    occ = g.occupied()
    seen = (g.free > 0) | occ
    # an office floor: walls are thin lines in a mostly free interior, and the robot's
    # own track runs through free cells
    assert 0.03 < occ.sum() / seen.sum() < 0.3
    i, j = g.spec.index(b.pos_m)
    assert np.mean(occ[i, j]) < 0.02
