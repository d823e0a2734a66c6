"""Solution-minus-reference errors in the plain form of earlier versions.

:func:`nav_errors` is :func:`mavpost.evaluate.align.align` without boresight or time
offset, returning only the error columns; :func:`error_stats` their simple per-column
statistics.  New code uses :mod:`mavpost.evaluate.align` and
:mod:`mavpost.evaluate.stats`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mavpost.evaluate import align as _align
from mavpost.evaluate.align import AlignConfig, align
from mavpost.log import NavSolution

POS_ERR = list(_align.POS_ERR)
VEL_ERR = list(_align.VEL_ERR)
ATT_ERR = list(_align.ATT_ERR)


def nav_errors(
    sol: NavSolution,
    ref: NavSolution,
    *,
    lever_arm_ba_b_m: Sequence[float] | None = None,
    max_gap_s: float = 0.1,
) -> pd.DataFrame:
    """Solution minus reference at the solution's epochs.

    Args:
        sol: the solution to judge.
        ref: the reference (body point, with attitude when a lever arm is given).
        lever_arm_ba_b_m: (3,) IMU-to-antenna lever arm, body frame, m; used when the
            solution is the antenna's (``sol.config["point"] == "antenna"``).
        max_gap_s: reference samples further apart than this are not interpolated.
    Returns:
        DataFrame with ``t_gps_s`` and the error columns ``dn_m … dyaw_rad`` (NaN where
        the reference has no value).
    Raises:
        DataError: the two solutions do not overlap in time.
    """
    la = None if lever_arm_ba_b_m is None else tuple(float(x) for x in lever_arm_ba_b_m)
    cfg = AlignConfig(max_gap_s=max_gap_s, antenna_lever_arm_b_m=la)  # type: ignore[arg-type]
    err = align(sol, ref, cfg).errors
    return err[["t_gps_s", *POS_ERR, *VEL_ERR, *ATT_ERR]]


def error_stats(err: pd.DataFrame, columns: Sequence[str] | None = None
                ) -> dict[str, dict[str, float]]:
    """Per error column: n, mean, std (1σ about the mean), rms, and |error| at the
    50th/95th percentile and maximum (NaN rows ignored)."""
    cols = columns or [c for c in (*POS_ERR, *VEL_ERR, *ATT_ERR) if c in err.columns]
    out: dict[str, dict[str, float]] = {}
    for c in cols:
        x = err[c].to_numpy(dtype=np.float64)
        x = x[np.isfinite(x)]
        if x.size == 0:
            out[c] = {"n": 0.0}
            continue
        a = np.abs(x)
        out[c] = {"n": float(x.size), "mean": float(x.mean()), "std": float(x.std()),
                  "rms": float(np.sqrt(np.mean(x**2))), "p50_abs": float(np.percentile(a, 50)),
                  "p95_abs": float(np.percentile(a, 95)), "max_abs": float(a.max())}
    return out
