"""Error statistics on constructed errors with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2, norm

from mavpost.evaluate.align import ATT_ERR, POS_ERR, VEL_ERR, sigma_name
from mavpost.evaluate.stats import (
    axis_stats,
    cumulative_frequency,
    detect_phases,
    error_statistics,
    frac_below,
    nees,
    phases_from_intervals,
)


def _table(n: int, **cols: np.ndarray) -> pd.DataFrame:
    base: dict[str, np.ndarray] = {c: np.full(n, np.nan) for c in (*POS_ERR, *VEL_ERR, *ATT_ERR)}
    for c in (*POS_ERR, *VEL_ERR, *ATT_ERR):
        base[sigma_name(c)] = np.full(n, np.nan)
    base.update(cols)
    return pd.DataFrame(base)


def test_a_known_bias() -> None:
    x = np.full(1000, -0.7)
    st = axis_stats(x)
    assert st is not None
    assert st.mean == pytest.approx(-0.7) and st.rms == pytest.approx(0.7)
    assert st.sigma == pytest.approx(0.0, abs=1e-12)
    assert st.max == pytest.approx(0.7) and st.p50 == pytest.approx(0.7)
    # bias b plus ±a square wave: σ = a, RMS = √(b² + a²)
    y = 2.0 + np.tile([0.5, -0.5], 500)
    sy = axis_stats(y)
    assert sy is not None
    assert (sy.mean, sy.sigma, sy.rms) == pytest.approx((2.0, 0.5, np.hypot(2.0, 0.5)))
    assert axis_stats([np.nan, np.nan]) is None


def test_percentiles_of_a_known_distribution() -> None:
    """|x| of N(0, σ²): the p-quantile of |x| is σ Φ⁻¹((1 + p)/2)."""
    rng = np.random.default_rng(11)
    sigma, n = 0.6, 400_000
    x = rng.normal(0.0, sigma, n)
    st = axis_stats(x)
    assert st is not None
    assert st.mean == pytest.approx(0.0, abs=4 * sigma / np.sqrt(n))
    assert st.sigma == pytest.approx(sigma, abs=4 * sigma / np.sqrt(2 * n))
    for p in (50, 68, 75, 95, 99):
        q = sigma * norm.ppf((1 + p / 100) / 2)
        # the quantile's sampling σ: √(p(1−p)/n) / density of |x| at q
        dens = 2 * norm.pdf(q / sigma) / sigma
        tol = 5 * np.sqrt(p / 100 * (1 - p / 100) / n) / dens
        assert getattr(st, f"p{p}") == pytest.approx(q, abs=tol)
    # the cumulative frequency curve at 0.5: the share of |x| < 0.5
    lv, fr = cumulative_frequency(x)
    assert np.all(np.diff(lv) >= 0) and fr[-1] == 1.0
    share = 2 * norm.cdf(0.5 / sigma) - 1
    assert float(np.interp(0.5, lv, fr)) == pytest.approx(share, abs=5e-3)
    assert frac_below(x, 0.5) == pytest.approx(share, abs=5e-3)


def test_quantities_and_norms_in_their_units() -> None:
    n = 100
    err = _table(n, dn_m=np.full(n, 3.0), de_m=np.full(n, 4.0), dd_m=np.full(n, 12.0),
                 droll_rad=np.full(n, np.radians(0.4)), dpitch_rad=np.full(n, np.radians(0.6)),
                 dyaw_rad=np.radians(np.linspace(-1, 1, n)))
    st = error_statistics(err)
    assert st["position_m"]["horizontal"]["rms"] == pytest.approx(5.0)
    assert st["position_m"]["3d"]["max"] == pytest.approx(13.0)
    assert st["attitude_deg"]["roll"]["mean"] == pytest.approx(0.4)
    assert st["attitude_deg"]["roll"]["frac_below_0_5"] == 1.0
    assert st["attitude_deg"]["pitch"]["frac_below_0_5"] == 0.0
    assert st["attitude_deg"]["yaw"]["frac_below_0_5"] == pytest.approx(0.5, abs=0.02)
    # velocity was not estimated: no empty entries
    assert "velocity_mps" not in st


def test_nees_of_consistent_and_overconfident_errors() -> None:
    rng = np.random.default_rng(2)
    n = 20_000
    sd = rng.uniform(0.5, 3.0, (n, 3))
    e = rng.normal(0.0, sd)
    cols = {c: e[:, k] for k, c in enumerate(POS_ERR)}
    cols.update({sigma_name(c): sd[:, k] for k, c in enumerate(POS_ERR)})
    out = nees(_table(n, **cols))
    assert set(out) == {"position"}
    p = out["position"]
    assert p["dof"] == 3 and p["n"] == n
    assert p["mean"] == pytest.approx(3.0, abs=5 * np.sqrt(2 * 3 / n))
    assert p["frac_in_95"] == pytest.approx(0.95, abs=5 * np.sqrt(0.05 * 0.95 / n))
    # σ claimed half the truth: NEES four times the dof
    cols.update({sigma_name(c): sd[:, k] / 2 for k, c in enumerate(POS_ERR)})
    over = nees(_table(n, **cols))["position"]
    assert over["mean"] == pytest.approx(12.0, rel=0.05)
    lo, hi = chi2.ppf([0.025, 0.975], 3)
    inside = chi2.cdf(hi / 4, 3) - chi2.cdf(lo / 4, 3)  # P(lo ≤ 4 χ²₃ ≤ hi)
    assert over["frac_in_95"] == pytest.approx(inside, abs=5 * np.sqrt(inside / n))


def test_phases_are_detected_from_the_reference_motion() -> None:
    t = np.arange(0.0, 90.0, 0.1)
    speed = np.where(t < 30, 0.0, 25.0)
    rate = np.where(t >= 60, np.radians(12.0), 0.0)  # a 30° bank turn at 25 m/s
    course = np.cumsum(rate) * 0.1 + 1.0
    lab = detect_phases(t, speed, np.angle(np.exp(1j * course)))
    assert set(lab[(t > 1) & (t < 29)]) == {"static"}
    assert set(lab[(t > 32) & (t < 58)]) == {"straight"}
    assert set(lab[(t > 62) & (t < 89)]) == {"turns"}
    known = phases_from_intervals(t, {"static": (0, 30), "cruise": (30, 90)})
    assert known[0] == "static" and known[-1] == "cruise"
