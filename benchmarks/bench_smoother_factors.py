"""Cost of handing GNSS rows to gtsam: one factor per epoch (rows vectorised, a robust
weight per row applied before) against one factor per measurement, and gtsam's
CustomFactor callback (what gtsam's own optimisers would call) for comparison.

    python benchmarks/bench_smoother_factors.py

Synthetic rows (3,300 epochs × 7 satellites, the sample flight's size); times are the
Python-side cost of building the linear factors of one Levenberg-Marquardt iteration.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import gtsam
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import machine
from mavpost.fusion.smoother.graph import K, X, jacobian_factor

N_EP, N_SAT = 3300, 7


def main() -> None:
    rng = np.random.default_rng(0)
    hp = rng.normal(size=(N_EP, N_SAT, 6))
    hc = np.zeros((N_EP, N_SAT, 2))
    hc[..., 0] = 1.0
    b = rng.normal(size=(N_EP, N_SAT))
    out: dict[str, float] = {}
    t = time.perf_counter()
    g = gtsam.GaussianFactorGraph()
    for k in range(N_EP):
        g.push_back(jacobian_factor([X(k), K(k)], [hp[k], hc[k]], b[k]))
    out["per_epoch_s"] = time.perf_counter() - t
    t = time.perf_counter()
    g2 = gtsam.GaussianFactorGraph()
    for k in range(N_EP):
        for i in range(N_SAT):
            g2.push_back(jacobian_factor([X(k), K(k)], [hp[k, i:i + 1], hc[k, i:i + 1]],
                                         b[k, i:i + 1]))
    out["per_measurement_s"] = time.perf_counter() - t
    # CustomFactor with a Python callback, linearised by gtsam (one call per factor)
    values = gtsam.Values()
    for k in range(N_EP):
        values.insert(X(k), gtsam.Pose3())
        values.insert(K(k), np.zeros(2))

    def make(k: int, read: bool) -> gtsam.CustomFactor:
        def err(_f: gtsam.CustomFactor, v: gtsam.Values, H: list | None) -> np.ndarray:
            if read:  # a real nonlinear factor reads its variables
                v.atPose3(X(k))
            if H is not None:
                H[0] = hp[k]
                H[1] = hc[k]
            return -b[k]
        return gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(N_SAT), [X(k), K(k)], err)

    factors = [make(k, True) for k in range(300)]
    t = time.perf_counter()
    for f in factors:
        f.linearize(values)
    out["custom_factor_full_values_per_call_us"] = (time.perf_counter() - t) / 300 * 1e6
    factors = [make(k, False) for k in range(300)]
    t = time.perf_counter()
    for f in factors:
        f.linearize(gtsam.Values())
    out["custom_factor_empty_values_per_call_us"] = (time.perf_counter() - t) / 300 * 1e6
    print(json.dumps({"machine": machine(), **{k: round(v, 3) for k, v in out.items()}},
                     indent=1))


if __name__ == "__main__":
    main()
