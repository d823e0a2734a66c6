"""The simulator's obstacle world, read from a flight's truth file — for checking paths only.

The truth file (``truth.json`` beside a simulated flight, key ``world``) describes vertical
cylinders, oriented boxes and moving spheres in the world frame w: the north-east-down
tangent plane at its ``origin``, ground z_w = 0 (see :mod:`mavpost.sim.world`).  The
replay never plans in it; it measures the true clearance of the paths the planners found.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mavpost.errors import FormatError
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.planning.world import AnalyticWorld

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TruthWorld:
    """The analytic truth world and where its frame lies.

    Attributes:
        world: obstacles in w (3-D, ids in :meth:`AnalyticWorld.clearance_each` order).
        origin_lla: (lat_rad, lon_rad, h_m) of w's origin.
        kinds: (K,) label of each obstacle (mast, tree, building, balloon, ...).
        path: the file.
    """

    world: AnalyticWorld
    origin_lla: tuple[float, float, float]
    kinds: tuple[str, ...]
    path: str

    def from_ecef(self, r_e_m: FloatArray) -> FloatArray:
        """(N, 3) positions in w of ECEF points."""
        lat0, lon0, h0 = self.origin_lla
        r0 = np.asarray(ecef_from_lla(lat0, lon0, h0))
        return np.asarray((np.asarray(r_e_m) - r0) @ np.asarray(C_ne(lat0, lon0)).T)


def parse_world(w: dict[str, Any], path: str = "") -> TruthWorld:
    """A :class:`TruthWorld` from the ``world`` dictionary of a truth file."""
    cyl = w.get("cylinders", [])
    box = w.get("boxes", [])
    mov = w.get("moving", [])
    o = w["origin"]

    def arr(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> FloatArray:
        return np.array([[float(r[k]) for k in keys] for r in rows],
                        dtype=np.float64).reshape(len(rows), len(keys))

    world = AnalyticWorld(
        dim=3,
        cyl_xy_m=arr(cyl, ("north_m", "east_m")),
        cyl_radius_m=arr(cyl, ("radius_m",))[:, 0],
        cyl_height_m=arr(cyl, ("height_m",))[:, 0],
        box_xy_m=arr(box, ("north_m", "east_m")),
        box_half_m=arr(box, ("half_length_m", "half_width_m")),
        box_yaw_rad=np.deg2rad(arr(box, ("yaw_deg",))[:, 0]),
        box_height_m=arr(box, ("height_m",))[:, 0],
        sph_p0_m=np.array([m["p0_w_m"] for m in mov], dtype=np.float64).reshape(len(mov), 3),
        sph_v_mps=np.array([m["v_w_mps"] for m in mov], dtype=np.float64).reshape(len(mov), 3),
        sph_radius_m=arr(mov, ("radius_m",))[:, 0],
        sph_t_ref_s=arr(mov, ("t_ref_gps_s",))[:, 0],
    )
    kinds = tuple(str(r.get("kind", "")) for r in (*cyl, *box, *mov))
    return TruthWorld(world, (float(np.deg2rad(o["lat_deg"])), float(np.deg2rad(o["lon_deg"])),
                              float(o["h_m"])), kinds, path)


def truth_world(path: str | Path) -> TruthWorld:
    """Read the obstacle world of a truth file.

    Raises:
        FormatError: not JSON, or no obstacle world in it.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FormatError(p, "", f"cannot read it as a truth file ({err}); give the "
                          "truth.json written beside a simulated flight") from err
    if not isinstance(doc, dict) or not isinstance(doc.get("world"), dict):
        raise FormatError(p, "key 'world'", "no obstacle world in this file; give the "
                          "truth.json written beside a simulated flight")
    try:
        return parse_world(doc["world"], str(p))
    except (KeyError, TypeError, ValueError) as err:
        raise FormatError(p, "key 'world'", f"obstacle world incomplete ({err})") from err
