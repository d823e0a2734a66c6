"""The RTS smoother's backward pass (with the filter's clone, its range-bias states with
a reset, and closed-loop resets) equals the batch least-squares solution of a
linear-Gaussian problem of the same shape."""

from __future__ import annotations

import numpy as np

from mavpost.fusion.filter import CLONE_IDX, ForwardStore
from mavpost.fusion.kalman import sequential_updates
from mavpost.fusion.rts import smooth_errors


def test_rts_equals_batch_least_squares_with_clone_and_resets() -> None:
    rng = np.random.default_rng(11)
    n, K, B = 17, 7, 3
    nc = n + CLONE_IDX.size
    m = nc + B  # filter states, clone, range-bias states (Gauss–Markov, diag φ)
    S = np.zeros((CLONE_IDX.size, n))
    S[np.arange(CLONE_IDX.size), CLONE_IDX] = 1.0
    Phi = [np.eye(n) + 0.05 * rng.normal(size=(n, n)) for _ in range(K)]
    A0 = rng.normal(size=(n, n))
    P0 = A0 @ A0.T / n + np.eye(n)
    Q = np.diag(rng.uniform(0.01, 0.1, n))
    x_true = [rng.multivariate_normal(np.zeros(n), P0)]
    for k in range(1, K):
        x_true.append(Phi[k] @ x_true[-1] + rng.multivariate_normal(np.zeros(n), Q))
    s2b = np.array([0.5, 1.0, 2.0])  # stationary variances of the bias states
    phib = [np.ones(B)] + [np.exp(-rng.uniform(0.05, 0.5, B)) for _ in range(1, K)]
    phib[4][1] = 0.0  # bias state 1 is reset at epoch 4 (a new satellite in its slot)
    qb = [s2b * (1 - p ** 2) for p in phib]
    b_true = [rng.normal(size=B) * np.sqrt(s2b)]
    for k in range(1, K):
        b_true.append(phib[k] * b_true[-1] + rng.normal(size=B) * np.sqrt(qb[k]))
    Hs, zs, rs = [], [], []
    for k in range(K):
        H = rng.normal(size=(5, m))
        if k == 0:
            H[:, n:nc] = 0.0  # no previous epoch for the first one
        r = rng.uniform(0.1, 0.5, 5)
        y = np.r_[x_true[k], S @ x_true[k - 1] if k else np.zeros(CLONE_IDX.size),
                  b_true[k]]
        zs.append(H @ y + rng.normal(size=5) * np.sqrt(r))
        Hs.append(H)
        rs.append(r)
    # the forward filter, closed loop, as run_filter does it
    P = np.zeros((m, m))
    P[:n, :n] = P0
    P[nc:, nc:] = np.diag(s2b)
    xh = np.zeros(n)
    bh = np.zeros(B)
    c_nom = np.zeros(CLONE_IDX.size)
    pri, post, dxs, phis, xpost = [], [], [], [], []
    u = np.zeros(m)
    for k in range(K):
        if k:
            P[n:nc, :] = P[CLONE_IDX, :]
            P[:, n:nc] = P[:, CLONE_IDX]
            c_nom = xh[CLONE_IDX].copy()
            xh = Phi[k] @ xh
            P[:n, :] = Phi[k] @ P[:n, :]
            P[:, :n] = P[:, :n] @ Phi[k].T
            P[:n, :n] += Q
            # the bias block as mavpost.fusion.rangebias.decay and reset do it
            d = np.r_[np.ones(nc), phib[k]]
            P = d[:, None] * P * d[None, :]
            P[nc:, nc:] += np.diag(qb[k])
            bh = phib[k] * bh
        pri.append(P.copy())
        dx = np.zeros(m)
        y = zs[k] - Hs[k] @ np.r_[xh, c_nom, bh]
        out = np.zeros(5, dtype=np.int64)
        sequential_updates(P, dx, Hs[k], y, rs[k], rs[k], 1e300, u, out, np.zeros(5),
                           np.zeros(5))
        xh = xh + dx[:n]
        bh = bh + dx[nc:]
        post.append(P.copy())
        dxs.append(dx)
        phis.append(Phi[k] if k else np.eye(n))
        xpost.append(np.r_[xh, bh])
    st = ForwardStore(n, np.array(pri), np.array(post), np.array(dxs), np.array(phis),
                      np.zeros(K, dtype=np.int64), np.arange(K, dtype=float),
                      np.array(phib))
    e_post, _, P_s = smooth_errors(st)
    x_s = np.array(xpost) + np.c_[e_post[:, :n], e_post[:, nc:]]
    # batch weighted least squares over (x_k, b_k), k = 0 … K−1
    nv = n + B
    N = nv * K
    rows, rhs, w = [], [], []

    def block(k: int, M: np.ndarray, bias: bool = False) -> np.ndarray:
        b = np.zeros((M.shape[0], N))
        o = k * nv + (n if bias else 0)
        b[:, o:o + M.shape[1]] = M
        return b

    rows.append(block(0, np.eye(n)))
    rhs.append(np.zeros(n))
    w.append(np.linalg.inv(P0))
    rows.append(block(0, np.eye(B), True))
    rhs.append(np.zeros(B))
    w.append(np.diag(1.0 / s2b))
    for k in range(1, K):
        rows.append(block(k, np.eye(n)) - block(k - 1, Phi[k]))
        rhs.append(np.zeros(n))
        w.append(np.linalg.inv(Q))
        rows.append(block(k, np.eye(B), True) - block(k - 1, np.diag(phib[k]), True))
        rhs.append(np.zeros(B))
        w.append(np.diag(1.0 / qb[k]))
    for k in range(K):
        Hk = block(k, Hs[k][:, :n]) + block(k, Hs[k][:, nc:], True)
        if k:
            Hk = Hk + block(k - 1, Hs[k][:, n:nc] @ S)
        rows.append(Hk)
        rhs.append(zs[k])
        w.append(np.diag(1.0 / rs[k]))
    info = sum(J.T @ W @ J for J, W in zip(rows, w, strict=True))
    b = sum(J.T @ W @ z for J, W, z in zip(rows, w, rhs, strict=True))
    x_ls = np.linalg.solve(info, b).reshape(K, nv)
    cov_ls = np.linalg.inv(info)
    scale = np.abs(x_ls).max()
    np.testing.assert_allclose(x_s, x_ls, rtol=0, atol=1e-9 * scale)
    keep = np.r_[0:n, nc:m]
    for k in range(K):
        np.testing.assert_allclose(P_s[k][np.ix_(keep, keep)],
                                   cov_ls[k * nv:(k + 1) * nv, k * nv:(k + 1) * nv],
                                   rtol=0, atol=1e-9 * np.abs(cov_ls).max())
    # and the smoother is not the filter: earlier epochs moved
    assert np.abs(e_post[:-1, :n]).max() > 1e-3 * scale
