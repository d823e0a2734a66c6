"""Pieces of the loosely-coupled filter: the INS mean velocity over an interval (with the
closed-loop corrections carried forward), the gyro-bias σ of a rest period held by
hand, the heading restart's velocity from interval means, and the re-opening of a
block the gate has shut out."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from mavpost.fusion.loose import (
    RELOCK_S,
    ReceiverFixes,
    _relocking_updates,
    _rest_rate_scatter,
    _velocity_at_epoch,
    mean_velocity,
)
from mavpost.fusion.states import POS, StateLayout
from mavpost.ins import strapdown as sd
from mavpost.log import IMU_GYRO


def test_mean_velocity_carries_the_corrections_forward() -> None:
    """A true velocity 1 + t m/s (north); the INS is 0.3 m/s low until a correction of
    +0.3 m/s at the sample of t = 0.5 s.  The mean over [0.25, 0.75] with the correction
    carried forward is the true mean (1.5 m/s); without it, 0.15 m/s low."""
    t = np.arange(0.0, 1.0001, 0.005)
    nav = np.full((t.size, sd.NX), np.nan)
    v_true = 1.0 + t
    i_k = int(np.flatnonzero(np.isclose(t, 0.5))[0])
    nav[:, 3] = v_true - np.where(np.arange(t.size) < i_k, 0.3, 0.0)
    nav[:, 4:6] = 0.0
    corr = [(i_k, np.array([0.3, 0.0, 0.0]))]
    v = mean_velocity(t, nav, corr, 0.25, 0.75, t.size - 1)
    assert v is not None and abs(v[0] - 1.5) < 1e-9 and abs(v[1]) < 1e-12
    v0 = mean_velocity(t, nav, [], 0.25, 0.75, t.size - 1)
    assert v0 is not None and abs(v0[0] - 1.35) < 3e-3
    # a window the stored samples do not reach yet, or NaN samples: no mean
    assert mean_velocity(t, nav, corr, 0.25, 0.75, i_k) is None
    nav[10, 3] = np.nan
    assert mean_velocity(t, nav, corr, 0.0, 0.25, t.size - 1) is None


def test_rest_rate_scatter_sees_a_hand_not_only_the_noise() -> None:
    """White rate noise: the σ of the mean is σ_w/√N (within 30 %).  A 0.3 Hz wobble of
    ±2° (a hand holding still) adds its share, 10× the white case's here."""
    rng = np.random.default_rng(3)
    fs, T = 100.0, 12.0
    t = np.arange(0.0, T, 1 / fs)
    s_w = math.radians(0.1)
    w = rng.normal(0.0, s_w, (t.size, 3))
    imu = pd.DataFrame({"t_gps_s": t, **{c: w[:, i] for i, c in enumerate(IMU_GYRO)}})
    white = _rest_rate_scatter(imu, 0.0, T)
    assert np.all(np.abs(white / (s_w / math.sqrt(t.size)) - 1.0) < 0.3)
    wob = math.radians(2.0) * 2 * math.pi * 0.3 * np.cos(2 * math.pi * 0.3 * t)
    imu2 = imu.copy()
    imu2[IMU_GYRO[0]] = w[:, 0] + wob
    hand = _rest_rate_scatter(imu2, 0.0, T)
    assert hand[0] > 10 * white[0] and abs(hand[1] / white[1] - 1.0) < 1e-12


def _fixes(t: np.ndarray, v: np.ndarray, t0: np.ndarray | None) -> ReceiverFixes:
    k = t.size
    return ReceiverFixes(t, np.zeros((k, 3)), v, np.ones((k, 3)), np.full((k, 3), 0.05),
                         "test", "test", t0)


def test_heading_restart_velocity_from_interval_means() -> None:
    """Interval means of v = 2 t (a = 2 m/s²) at 4 Hz: the mean over (t − 0.25, t] is
    2 (t − 0.125); carried to t it is 2 t exactly, with σ grown by the 0.25 m/s carried.
    An instantaneous velocity is taken as it is."""
    t = np.arange(1.0, 3.0, 0.25)
    v = np.zeros((t.size, 3))
    v[:, 0] = 2.0 * (t - 0.125)
    fx = _fixes(t, v, t - 0.25)
    vr, s = _velocity_at_epoch(fx, v, 4)
    assert abs(vr[0] - 2.0 * t[4]) < 1e-12 and abs(s[0] - math.hypot(0.05, 0.25)) < 1e-12
    vi, si = _velocity_at_epoch(_fixes(t, v, None), v, 4)
    assert vi[0] == v[4, 0] and si[0] == 0.05


def test_a_block_shut_out_by_the_gate_is_reopened() -> None:
    """The state is 50 m off and its σ says 1 m: the gate rejects the 1 m position fixes.
    Within RELOCK_S of rejections nothing changes; after it the block re-opens to the
    misfit, the fix is used and the state comes to it."""
    layout = StateLayout(20)
    m = layout.n_aug
    P = np.eye(m) * 1.0
    u = np.zeros(m)
    H = np.zeros((3, m))
    H[:, POS] = np.eye(3)
    y = np.array([50.0, 0.0, 0.0])
    r = np.ones(3)
    since = np.full(3, np.nan)
    gate = 10.83
    for t in np.arange(0.0, RELOCK_S, 0.25):
        dx = np.zeros(m)
        out, re = _relocking_updates(P, dx, H, y, r, r, gate, u, POS, since, float(t))
        assert not re and out.reason[0] == "gate" and dx[0] == 0.0
        assert out.used[1] and out.used[2]
    dx = np.zeros(m)
    out, re = _relocking_updates(P, dx, H, y, r, r, gate, u, POS, since, RELOCK_S)
    assert re and out.used[0] and out.reason[0] == ""
    assert dx[0] > 45.0 and np.all(np.isnan(since))


def test_considered_state_keeps_its_value_and_variance() -> None:
    """A position fix with the yaw (8) considered: the yaw and its variance do not move,
    the other states update as the optimal filter would where they do not depend on the
    yaw, and the result is the Joseph form of that gain (symmetric, PSD)."""
    from mavpost.fusion.closedloop import gated_updates

    rng = np.random.default_rng(5)
    m = StateLayout(20).n_aug
    A = rng.normal(size=(m, m)) * 0.1
    P0 = A @ A.T + np.eye(m) * 0.5
    H = np.zeros((1, m))
    H[0, 0] = 1.0
    y, r = np.array([2.0]), np.array([1.0])
    P, dx = P0.copy(), np.zeros(m)
    out = gated_updates(P, dx, H, y, r, r, 1e9, np.zeros(m), (8,))
    assert out.used == [True] and dx[8] == 0.0 and P[8, 8] == P0[8, 8]
    k = P0[:, 0] / (P0[0, 0] + 1.0)
    k[8] = 0.0
    IKH = np.eye(m) - np.outer(k, H[0])
    assert np.allclose(P, IKH @ P0 @ IKH.T + np.outer(k, k), atol=1e-12)
    assert np.min(np.linalg.eigvalsh(0.5 * (P + P.T))) > 0
    P2, dx2 = P0.copy(), np.zeros(m)
    gated_updates(P2, dx2, H, y, r, r, 1e9, np.zeros(m))
    assert np.allclose(np.delete(dx, 8), np.delete(dx2, 8))


def test_yaw_observable_needs_a_resolved_acceleration() -> None:
    """1 m/s² for 2 s with 0.05 m/s velocity σ: observable; the same in hover (no change
    of velocity), or hidden under a 5° tilt σ (0.86 m/s² of specific-force doubt): not."""
    from mavpost.fusion.loose import _yaw_observable

    t = np.arange(0.0, 4.01, 0.25)
    v = np.zeros((t.size, 3))
    v[:, 0] = 1.0 * t
    fx = _fixes(t, v, None)
    m = StateLayout(20).n_aug
    P = np.eye(m) * math.radians(0.5) ** 2
    P[12:15, 12:15] = np.eye(3) * 0.02 ** 2
    e = t.size - 1
    assert _yaw_observable(fx, v, e, P)
    assert not _yaw_observable(fx, np.zeros_like(v), e, P)
    P[6, 6] = P[7, 7] = math.radians(5.0) ** 2
    assert not _yaw_observable(fx, v, e, P)
