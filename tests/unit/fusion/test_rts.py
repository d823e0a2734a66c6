"""The RTS smoother's backward pass (with the filter's clone and closed-loop resets)
equals the batch least-squares solution of a linear-Gaussian problem of the same shape."""

from __future__ import annotations

import numpy as np

from mavpost.fusion.filter import CLONE_IDX, ForwardStore
from mavpost.fusion.kalman import sequential_updates
from mavpost.fusion.rts import smooth_errors


def test_rts_equals_batch_least_squares_with_clone_and_resets() -> None:
    rng = np.random.default_rng(11)
    n, K = 17, 7
    m = n + CLONE_IDX.size
    S = np.zeros((CLONE_IDX.size, n))
    S[np.arange(CLONE_IDX.size), CLONE_IDX] = 1.0
    Phi = [np.eye(n) + 0.05 * rng.normal(size=(n, n)) for _ in range(K)]
    A0 = rng.normal(size=(n, n))
    P0 = A0 @ A0.T / n + np.eye(n)
    Q = np.diag(rng.uniform(0.01, 0.1, n))
    x_true = [rng.multivariate_normal(np.zeros(n), P0)]
    for k in range(1, K):
        x_true.append(Phi[k] @ x_true[-1] + rng.multivariate_normal(np.zeros(n), Q))
    Hs, zs, rs = [], [], []
    for k in range(K):
        H = rng.normal(size=(5, m))
        if k == 0:
            H[:, n:] = 0.0  # no previous epoch for the first one
        r = rng.uniform(0.1, 0.5, 5)
        y = np.r_[x_true[k], S @ x_true[k - 1] if k else np.zeros(CLONE_IDX.size)]
        zs.append(H @ y + rng.normal(size=5) * np.sqrt(r))
        Hs.append(H)
        rs.append(r)
    # the forward filter, closed loop, as run_filter does it
    P = np.zeros((m, m))
    P[:n, :n] = P0
    xh = np.zeros(n)
    c_nom = np.zeros(CLONE_IDX.size)
    pri, post, dxs, phis, xpost = [], [], [], [], []
    u = np.zeros(m)
    for k in range(K):
        if k:
            P[n:, :] = P[CLONE_IDX, :]
            P[:, n:] = P[:, CLONE_IDX]
            c_nom = xh[CLONE_IDX].copy()
            xh = Phi[k] @ xh
            P[:n, :] = Phi[k] @ P[:n, :]
            P[:, :n] = P[:, :n] @ Phi[k].T
            P[:n, :n] += Q
        pri.append(P.copy())
        dx = np.zeros(m)
        y = zs[k] - Hs[k] @ np.r_[xh, c_nom]
        out = np.zeros(5, dtype=np.int64)
        sequential_updates(P, dx, Hs[k], y, rs[k], rs[k], 1e300, u, out, np.zeros(5),
                           np.zeros(5))
        xh = xh + dx[:n]
        post.append(P.copy())
        dxs.append(dx)
        phis.append(Phi[k] if k else np.eye(n))
        xpost.append(xh.copy())
    st = ForwardStore(n, np.array(pri), np.array(post), np.array(dxs), np.array(phis),
                      np.zeros(K, dtype=np.int64), np.arange(K, dtype=float))
    e_post, _, P_s = smooth_errors(st)
    x_s = np.array(xpost) + e_post[:, :n]
    # batch weighted least squares over x_0 … x_{K−1}
    N = n * K
    rows, rhs, w = [], [], []

    def block(k: int, M: np.ndarray) -> np.ndarray:
        b = np.zeros((M.shape[0], N))
        b[:, k * n:(k + 1) * n] = M
        return b

    rows.append(block(0, np.eye(n)))
    rhs.append(np.zeros(n))
    w.append(np.linalg.inv(P0))
    for k in range(1, K):
        rows.append(block(k, np.eye(n)) - block(k - 1, Phi[k]))
        rhs.append(np.zeros(n))
        w.append(np.linalg.inv(Q))
    for k in range(K):
        Hk = block(k, Hs[k][:, :n])
        if k:
            Hk = Hk + block(k - 1, Hs[k][:, n:] @ S)
        rows.append(Hk)
        rhs.append(zs[k])
        w.append(np.diag(1.0 / rs[k]))
    info = sum(J.T @ W @ J for J, W in zip(rows, w, strict=True))
    b = sum(J.T @ W @ z for J, W, z in zip(rows, w, rhs, strict=True))
    x_ls = np.linalg.solve(info, b).reshape(K, n)
    cov_ls = np.linalg.inv(info)
    scale = np.abs(x_ls).max()
    np.testing.assert_allclose(x_s, x_ls, rtol=0, atol=1e-9 * scale)
    for k in range(K):
        np.testing.assert_allclose(P_s[k][:n, :n], cov_ls[k * n:(k + 1) * n, k * n:(k + 1) * n],
                                   rtol=0, atol=1e-9 * np.abs(cov_ls).max())
    # and the smoother is not the filter: earlier epochs moved
    assert np.abs(e_post[:-1, :n]).max() > 1e-3 * scale
