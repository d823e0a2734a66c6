"""The range-bias states of the tightly-coupled filter: slots, transition, resets, rows."""

from __future__ import annotations

import math

import numpy as np

from mavpost.fusion import rangebias as rb
from mavpost.gnss.models import pseudorange_kernel

TAU = np.array([1800.0, 7200.0, 30.0])


def _block(k: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A random covariance over 5 other states + the block of k slots, its parameters
    and stationary variances."""
    rng = np.random.default_rng(seed)
    nb = rb.n_bias(k)
    m = 5 + nb
    A = rng.normal(size=(m, m))
    P = A @ A.T / m + 0.1 * np.eye(m)
    bpar = np.r_[TAU, 0.25, 1.0]
    bs2 = np.r_[0.25, rng.uniform(0.3, 2.0, k), np.full(k, 1.0)]
    return P, bpar, bs2, rng.normal(size=nb)


def test_one_step_equals_many_small_steps_and_the_exact_gauss_markov_solution() -> None:
    k = 3
    P0, bpar, bs2, b0 = _block(k)
    phi = np.zeros(rb.n_bias(k))
    P1, bn1 = P0.copy(), b0.copy()
    rb.decay(P1, bn1, 5, k, 40.0, bpar, bs2, phi)
    P2, bn2 = P0.copy(), b0.copy()
    for _ in range(400):
        rb.decay(P2, bn2, 5, k, 0.1, bpar, bs2, phi)
    np.testing.assert_allclose(P1, P2, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(bn1, bn2, rtol=1e-10)
    # the exact transition: diag(φ) on the block, σ²(1 − φ²) added, the rest untouched
    tau = np.r_[TAU[0], np.full(k, TAU[1]), np.full(k, TAU[2])]
    ph = np.r_[np.ones(5), np.exp(-40.0 / tau)]
    want = ph[:, None] * P0 * ph[None, :]
    want[5:, 5:] += np.diag(bs2 * (1 - np.exp(-80.0 / tau)))
    np.testing.assert_allclose(P1, want, rtol=1e-12)
    np.testing.assert_allclose(bn1, b0 * ph[5:], rtol=1e-12)


def test_variance_rate_is_the_continuous_model_by_finite_differences() -> None:
    # dP_bb/dt = −2 P_bb / τ + 2 σ² / τ,  dP_xb/dt = −P_xb / τ  (ẋ = −x/τ + w)
    k = 2
    P0, bpar, bs2, b0 = _block(k, seed=5)
    tau = np.r_[TAU[0], np.full(k, TAU[1]), np.full(k, TAU[2])]
    h = 1e-3
    P1 = P0.copy()
    rb.decay(P1, b0.copy(), 5, k, h, bpar, bs2, np.zeros(rb.n_bias(k)))
    rate = (P1 - P0) / h
    d = np.diag(P0)[5:]
    np.testing.assert_allclose(np.diag(rate)[5:], -2 * d / tau + 2 * bs2 / tau, rtol=1e-3)
    np.testing.assert_allclose(rate[:5, 5:], -P0[:5, 5:] / tau[None, :], rtol=1e-3)
    np.testing.assert_allclose(rate[:5, :5], 0.0, atol=1e-12)


def test_stationary_variance_is_kept() -> None:
    k = 2
    nb = rb.n_bias(k)
    bpar = np.r_[TAU, 0.25, 1.0]
    bs2 = np.r_[0.25, 0.5, 0.7, 1.0, 1.0]
    P = np.diag(bs2.copy())
    for dt in (0.25, 3.0, 1e4):
        rb.decay(P, np.zeros(nb), 0, k, dt, bpar, bs2, np.zeros(nb))
        np.testing.assert_allclose(np.diag(P), bs2, rtol=1e-12)


def test_slots_are_never_shared_within_an_epoch_and_survive_a_gap() -> None:
    # epochs: {1,2,3}, {1,2}, {2,3,4}, {1,4,5}, {2,6,7}
    eps = [[1, 2, 3], [1, 2], [2, 3, 4], [1, 4, 5], [2, 6, 7]]
    start = np.cumsum([0] + [len(e) for e in eps]).astype(np.int64)
    sat = np.array([s for e in eps for s in e], dtype=np.int64)
    slot, k = rb.assign_slots(start, sat)
    assert k == 4  # three at most in one epoch, plus one
    for e in range(len(eps)):
        s = slot[start[e]:start[e + 1]]
        assert len(set(s.tolist())) == s.size
    of = {(e, int(sat[j])): int(slot[j]) for e in range(len(eps))
          for j in range(start[e], start[e + 1])}
    assert of[(0, 3)] == of[(2, 3)]  # 3 keeps its slot over the epoch it was missing
    assert of[(0, 1)] == of[(1, 1)] == of[(3, 1)]
    # epoch 3: 5 needs a slot, none is free: it takes the one of 2 (seen at epoch 2, as 3,
    # the first of the two); epoch 4: 2 comes back and takes 3's slot (seen longest ago),
    # 6 and 7 then those of 1 and 5 (epoch 3)
    assert of[(3, 5)] == of[(0, 2)]
    assert of[(4, 2)] == of[(2, 3)]
    assert of[(4, 6)] == of[(3, 1)] and of[(4, 7)] == of[(3, 5)]


def test_new_satellite_resets_both_states_new_ephemeris_the_slow_one() -> None:
    k = 2
    P, bpar, bs2, bn = _block(k, seed=9)
    nb = rb.n_bias(k)
    owner = np.array([11, 12], dtype=np.int64)
    owner_eph = np.array([100, 200], dtype=np.int64)
    phi = np.ones(nb)
    slot = np.array([0, 1], dtype=np.int64)
    rb.prepare_rows(P, bn, 5, k, slot, np.array([11, 13], dtype=np.int64),
                    np.array([101, 300], dtype=np.int64), np.array([0.4, 0.9]), bpar,
                    bs2, owner, owner_eph, phi)
    ib0, im0, ib1, im1 = 5 + 1, 5 + 1 + k, 5 + 2, 5 + 2 + k
    # slot 0: same satellite, new ephemeris → its slow bias only
    assert P[ib0, ib0] == 0.4 and np.count_nonzero(P[ib0]) == 1 and bn[1] == 0.0
    assert np.count_nonzero(P[im0]) > 1 and phi[1 + k] == 1.0
    # slot 1: a new satellite → both
    for i, s2 in ((ib1, 0.9), (im1, 1.0)):
        assert P[i, i] == s2 and np.count_nonzero(P[i]) == 1
    assert phi[1] == phi[2] == phi[2 + k] == 0.0
    assert owner.tolist() == [11, 13] and owner_eph.tolist() == [101, 300]


def test_pseudorange_row_of_the_block_by_finite_differences() -> None:
    # z = ρ(r_a) + c δt − c δt_s + delay + α I + b_slot + m_slot: the block's row entries
    # and the prediction's part, against differences of the full model
    k = 3
    ob = 4
    nb = rb.n_bias(k)
    r_a = np.array([[3.9e6, 0.7e6, 4.9e6]])
    r_s = np.array([[1.5e7, 0.5e7, 2.0e7]])
    iono = np.array([4.2])
    slot = np.array([1], dtype=np.int64)
    x0 = np.array([0.3, -0.2, 0.5, 0.1, 0.7, -0.4, 0.2])

    def z(bias: np.ndarray) -> float:
        zh, _ = pseudorange_kernel(r_a, np.zeros(1), r_s, np.zeros(1), np.array([2.0]))
        H = np.zeros((1, ob + nb))
        rb.rows_into(H, ob, k, slot, iono, bias, zh)
        return float(zh[0])

    H = np.zeros((1, ob + nb))
    rb.rows_into(H, ob, k, slot, iono, np.zeros(nb), np.zeros(1))
    for i in range(nb):
        d = np.zeros(nb)
        d[i] = 1e-3
        fd = (z(x0 + d) - z(x0 - d)) / 2e-3
        assert math.isclose(H[0, ob + i], fd, abs_tol=1e-6)
    assert H[0, ob] == 4.2 and H[0, ob + 1 + 1] == 1.0 and H[0, ob + 1 + k + 1] == 1.0


def test_multipath_sigma_is_recovered_from_code_minus_carrier() -> None:
    # 6 tracks of 400 s at 4 Hz: CMC = ambiguity + GM multipath (σ 1.5 m, τ 30 s) +
    # white code noise (σ 0.8–1.6 m, known) + a slow ionosphere ramp (2I, 1 cm/s)
    rng = np.random.default_rng(21)
    dt, n, sig, tau = 0.25, 1600, 1.5, 30.0
    t_all, cmc_all, tr_all, w_all = [], [], [], []
    ph = math.exp(-dt / tau)
    for k in range(6):
        mp = np.empty(n)
        mp[0] = rng.normal() * sig
        for i in range(1, n):
            mp[i] = ph * mp[i - 1] + rng.normal() * sig * math.sqrt(1 - ph * ph)
        w = np.full(n, 0.8 + 0.16 * k)
        t = 1000.0 + dt * np.arange(n)
        cmc_all.append(rng.integers(-1e6, 1e6) * 0.19 + mp + rng.normal(size=n) * w
                       + 0.01 * (t - t[0]))
        t_all.append(t)
        tr_all.append(np.full(n, k))
        w_all.append(w)
    cmc = np.concatenate(cmc_all)
    cmc[17] += 50.0  # a code outlier does not spoil it
    s, c, pairs = rb.multipath_from_log(np.concatenate(t_all), cmc, np.concatenate(tr_all),
                                        np.concatenate(w_all), tau)
    assert pairs > 10000
    assert abs(s - sig) < 0.25 * sig  # 6 tracks of ~13 τ each: a few % to 20 % scatter
    assert abs(c) < 0.3


def test_tracks_break_at_slips_and_new_satellites() -> None:
    prev = np.array([-1, -1, 0, 1, 2, -1, 4], dtype=np.int64)
    slip = np.array([0, 0, 0, 1, 0, 0, 0])
    assert rb.carrier_tracks(prev, slip).tolist() == [0, 1, 0, 2, 0, 3, 0]
