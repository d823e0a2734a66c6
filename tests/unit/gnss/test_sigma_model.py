"""The σ model's common atmosphere: SPP's sandwich covariance and the TDCP change term."""

from __future__ import annotations

import numpy as np

from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import tdcp_rate_sigma_m, tdcp_sigma_m
from mavpost.gnss.spp import wls_covariance


def _problem(rng: np.random.Generator, n_s: int = 8) -> tuple[np.ndarray, ...]:
    u = rng.normal(size=(1, n_s, 3))
    u[..., 2] = np.abs(u[..., 2]) + 0.2
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    h = np.concatenate([-u, np.ones((1, n_s, 1))], axis=-1)
    sin_el = u[..., 2]
    a = 0.5 * 3.0 / sin_el            # a common ionosphere-like error, mapped
    sig2 = 0.3 ** 2 + (0.3 / sin_el) ** 2 + a ** 2
    w = 1.0 / sig2
    ninv = np.linalg.inv(np.einsum("esi,es,esj->eij", h, w, h))
    return h, w, a, sig2, ninv


def test_sandwich_equals_the_dense_form() -> None:
    rng = np.random.default_rng(3)
    h, w, a, sig2, ninv = _problem(rng)
    cov = wls_covariance(ninv, h, w, (a,))
    r = np.diag(sig2[0] - a[0] ** 2) + np.outer(a[0], a[0])
    k = ninv[0] @ h[0].T @ np.diag(w[0])
    np.testing.assert_allclose(cov[0], k @ r @ k.T, rtol=1e-10, atol=1e-12)
    # without common errors it is the usual inverse normal matrix
    np.testing.assert_allclose(wls_covariance(ninv, h, w, ())[0], ninv[0], rtol=1e-10)


def test_a_clock_like_common_error_leaves_the_position() -> None:
    """An error equal on every satellite goes into the receiver clock only."""
    rng = np.random.default_rng(4)
    h, w, _, _, ninv = _problem(rng)
    c = np.full_like(w, 0.8)
    indep = np.linalg.inv(np.einsum("esi,es,esj->eij", h, w, h))  # c² counted as white
    cov = wls_covariance(ninv, h, w, (c,))
    assert np.all(np.diag(cov[0])[:3] < np.diag(indep[0])[:3])
    # Monte Carlo of the estimator with that one common error
    n = 4000
    e = rng.normal(size=(n, w.shape[1])) * np.sqrt(1.0 / w[0] - 0.64) + 0.8 * rng.normal(
        size=(n, 1))
    x = e @ (ninv[0] @ h[0].T @ np.diag(w[0])).T
    # a sample variance of n draws has a relative 1σ of √(2/n) = 2.2 %: 10 % is 4.5σ
    np.testing.assert_allclose(np.diag(np.cov(x.T))[:3], np.diag(cov[0])[:3], rtol=0.1)


def test_tdcp_change_term_from_the_models_change() -> None:
    cfg = GnssModelConfig()
    el, dt = np.deg2rad(np.array([10.0, 60.0])), np.array([30.0, 30.0])
    base = tdcp_rate_sigma_m(cfg, el, dt)
    np.testing.assert_allclose(base, cfg.phase_rate_mps * dt / np.sin(el))
    s = tdcp_rate_sigma_m(cfg, el, dt, d_iono_m=[0.02, 0.0], d_tropo_m=[0.0, 0.1])
    np.testing.assert_allclose(s ** 2, base ** 2 + [(cfg.iono_frac * 0.02) ** 2,
                                                    (cfg.tropo_frac * 0.1) ** 2])
    full = tdcp_sigma_m(cfg, el, el, dt, [0.02, 0.0], [0.0, 0.1])
    assert np.all(full > s)
