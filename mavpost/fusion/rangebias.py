"""Time-correlated pseudorange errors as filter states (instead of inflating R).

A pseudorange of satellite s, after the broadcast corrections (satellite clock, TGD,
Klobuchar ionosphere I_s, Saastamoinen troposphere, Sagnac), still carries

    z_s − ẑ_s = α I_s + b_s + m_s + w_s,

* w_s — the receiver's white code noise, σ_w = the datasheet's zenith code σ / sin el
  (``gnss.code_sigma_zenith_m``): the measurement noise R of the update, nothing more;
* m_s — code **multipath**, first-order Gauss–Markov per satellite, σ_mp and τ_mp
  (``filter.code_multipath_sigma_m`` [1.0 m], ``filter.code_multipath_tau_s`` [30 s]):
  a single-frequency patch antenna's code multipath is of the order of a metre
  (Braasch, in Parkinson & Spilker 1996, vol. I ch. 14: 0.5–2 m for the C/A code of
  a narrow-correlator receiver) and, on a moving platform, decorrelates within tens
  of seconds (the reflector geometry changes with the vehicle's motion; a static
  antenna's multipath keeps for minutes);
* b_s — the slowly varying **model error** of that satellite: broadcast orbit and clock
  (signal-in-space range error) and residual troposphere, σ_b from the GNSS layer's σ
  model (:func:`mavpost.gnss.corrected.code_sigma_m`: its σ² minus the white part and
  the common share of the ionosphere's, i.e. the SISRE/URA term, ``tropo_frac`` · T and
  the satellite's own share of the residual ionosphere, below), first-order
  Gauss–Markov with τ_b = ``filter.orbit_error_tau_s`` [7200 s]: GPS broadcast
  ephemerides are uploaded every 2 hours and fitted over 4 (IS-GPS-200, fit interval
  flag 0), so their error changes over hours, not seconds;
* α I_s — the **residual ionosphere**, one state common to all satellites: the error of
  the Klobuchar model as a relative scale α of its own slant delay I_s (the model's
  geometry — obliquity and pierce point — is right to first order, its amplitude is
  not), of the layer's ``iono_frac`` (0.5: Klobuchar removes about half of the
  delay, RMS; Klobuchar 1987, IEEE TAES 23(3)) the common share below, Gauss–Markov with
  τ_α = ``filter.iono_residual_tau_s`` [1800 s] (residual ionosphere errors are
  correlated over about half an hour, the figure GNSS/INS texts use for them, e.g.
  Groves 2013, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
  Systems*, 2nd ed., ch. 9).  It is common because
  one receiver sees one ionosphere; what is not common (the model's errors that differ
  between pierce points) is each satellite's own: the residual variance (iono_frac I_s)²
  is split, ``gnss.iono_common_share`` [0.75] of it on α (σ_α² = share · iono_frac²),
  the rest added to b_s.

**States.**  After the filter states and the TDCP clone (:mod:`mavpost.fusion.states`)
come 1 + 2K states: α, then b of K satellite slots, then m of the same slots.  A slot
holds one tracked satellite; the slots are assigned before the run from the table of
pseudoranges (:func:`assign_slots`, K = the most satellites in one epoch + 1, so a
satellite that drops out for a while keeps its slot until a new one needs it).  When a
slot changes satellite (a new track) both its states are reset to zero with their
full σ and no correlation; when the satellite's broadcast ephemeris changes
(a new upload) its b is reset.  The filter is closed loop on these states too: the
estimates are kept as a nominal (``bnom``) that the prediction ẑ adds and that decays
with the process (its mean), and the error state is reset after each epoch.

**Transition.**  Each state x of the block is a Gauss–Markov process,
ẋ = −x/τ + w, with stationary variance σ²; over an interval Δt exactly

    x(t+Δt) = φ x(t) + w_d,  φ = exp(−Δt/τ),  E[w_d²] = σ² (1 − φ²),

and the block is uncoupled from the navigation errors in the dynamics, so over the
whole time since the last epoch the navigation part moves with the propagation's Φ
(:mod:`mavpost.fusion.errormodel`, which leaves the states after n unchanged) and this
block with diag(φ): P_xb ← Φ P_xb φ, P_bb ← φ P_bb φ + diag(σ²(1 − φ²)) — applied once
per epoch (:func:`decay`), exact for any Δt (tests/unit/fusion/test_rangebias.py
checks it against many small steps and the stationary variance).  A reset is the
transition φ = 0 with w_d of variance σ² (what the RTS smoother uses, ``bias_phi``).

**Measurement rows.**  ∂z_s/∂α = I_s, ∂z_s/∂b_s = ∂z_s/∂m_s = 1 (the rest of the row is
the antenna-position and clock part of :mod:`mavpost.fusion.measurements`), and
R = σ_w² only.  The innovation test uses the innovation variance h P hᵀ + σ_w², which
includes the bias states' variances, so a 50 m outlier stays far outside it.

Written here: the state bookkeeping is the filter's own; the arithmetic is a few lines
per state in numba (no library offers per-satellite bias states for an external
filter).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

NPAR = 5
"""Length of the parameter vector ``bpar``: τ_α, τ_b, τ_mp (s), σ_α², σ_mp²."""


def n_bias(k_slots: int) -> int:
    """States of the block for ``k_slots`` slots: α, K slow biases, K multipath."""
    return 1 + 2 * k_slots


def assign_slots(epoch_start: IntArray, sat: IntArray) -> tuple[IntArray, int]:
    """A slot per pseudorange row: (slot (M,), K slots).

    Args:
        epoch_start: (E+1,) the rows of epoch e are epoch_start[e]:epoch_start[e+1].
        sat: (M,) satellite code of each row.
    Every satellite keeps its slot while the slot is not needed by another one; a
    satellite without a slot takes a free one, else the one whose satellite was seen
    longest ago (and is not in the epoch).  No two rows of one epoch share a slot.
    """
    counts = np.diff(epoch_start)
    k_slots = int(counts.max()) + 1 if counts.size else 1
    owner = np.full(k_slots, -1, dtype=np.int64)
    last = np.full(k_slots, -1, dtype=np.int64)
    slot_of: dict[int, int] = {}
    out = np.empty(sat.size, dtype=np.int64)
    for e in range(counts.size):
        a, b = int(epoch_start[e]), int(epoch_start[e + 1])
        here = {int(s) for s in sat[a:b]}
        for j in range(a, b):
            s = int(sat[j])
            k = slot_of.get(s, -1)
            if k < 0:
                free = np.flatnonzero(owner < 0)
                if free.size:
                    k = int(free[0])
                else:
                    cand = [i for i in range(k_slots) if int(owner[i]) not in here]
                    k = min(cand, key=lambda i: int(last[i]))
                    del slot_of[int(owner[k])]
                owner[k] = s
                slot_of[s] = k
            last[k] = e
            out[j] = k
    return out, k_slots


@njit(cache=True)
def decay(P: np.ndarray, bnom: np.ndarray, ob: int, k_slots: int, dt: float,
          bpar: np.ndarray, bs2: np.ndarray, phi_out: np.ndarray) -> None:
    """Propagate the block (module docstring, *Transition*) over dt seconds in place.

    Args:
        P: (m, m) covariance; the block is P[ob:ob+1+2K, ...].
        bnom: (1+2K,) nominal (estimated) values, decayed with the process mean.
        bpar: (NPAR,) τ_α, τ_b, τ_mp, σ_α², σ_mp².
        bs2: (1+2K,) stationary variance of each state (0 for a slot not yet used).
        phi_out: (1+2K,) receives φ of each state.
    """
    m = P.shape[0]
    nb = 1 + 2 * k_slots
    for i in range(nb):
        tau = bpar[0] if i == 0 else (bpar[1] if i <= k_slots else bpar[2])
        ph = math.exp(-dt / tau) if dt > 0.0 else 1.0
        phi_out[i] = ph
        if ph == 1.0:
            continue
        r = ob + i
        for j in range(m):
            P[r, j] *= ph
            P[j, r] *= ph
        P[r, r] += bs2[i] * (1.0 - ph * ph)
        bnom[i] *= ph


@njit(cache=True)
def reset(P: np.ndarray, bnom: np.ndarray, ob: int, i: int, s2: float) -> None:
    """State i of the block starts afresh: zero mean, variance s2, uncorrelated."""
    r = ob + i
    for j in range(P.shape[0]):
        P[r, j] = 0.0
        P[j, r] = 0.0
    P[r, r] = s2
    bnom[i] = 0.0


@njit(cache=True)
def prepare_rows(P: np.ndarray, bnom: np.ndarray, ob: int, k_slots: int,
                 slot: np.ndarray, sat: np.ndarray, eph: np.ndarray, slow2: np.ndarray,
                 bpar: np.ndarray, bs2: np.ndarray, owner: np.ndarray,
                 owner_eph: np.ndarray, phi_out: np.ndarray) -> None:
    """Before an epoch's updates: reset the slots of the rows (slot, sat, ephemeris
    record eph, slow-bias variance slow2 per row) that changed satellite or ephemeris,
    and refresh their stationary variances.  ``owner``/``owner_eph`` (K,) hold what
    each slot carries; a reset sets φ = 0 in ``phi_out``."""
    for j in range(slot.size):
        k = slot[j]
        ib, im = 1 + k, 1 + k_slots + k
        bs2[ib] = slow2[j]
        bs2[im] = bpar[4]
        if owner[k] != sat[j]:
            owner[k] = sat[j]
            owner_eph[k] = eph[j]
            reset(P, bnom, ob, ib, slow2[j])
            reset(P, bnom, ob, im, bpar[4])
            phi_out[ib] = 0.0
            phi_out[im] = 0.0
        elif owner_eph[k] != eph[j]:
            owner_eph[k] = eph[j]
            reset(P, bnom, ob, ib, slow2[j])
            phi_out[ib] = 0.0


@njit(cache=True)
def rows_into(H: np.ndarray, ob: int, k_slots: int, slot: np.ndarray, iono: np.ndarray,
              bnom: np.ndarray, zh: np.ndarray) -> None:
    """Add the block's part to pseudorange rows H (S, m) and predictions zh (S,):
    ∂/∂α = I_s, ∂/∂b_s = ∂/∂m_s = 1; ẑ += α̂ I_s + b̂_s + m̂_s."""
    for j in range(slot.size):
        k = slot[j]
        H[j, ob] = iono[j]
        H[j, ob + 1 + k] = 1.0
        H[j, ob + 1 + k_slots + k] = 1.0
        zh[j] += bnom[0] * iono[j] + bnom[1 + k] + bnom[1 + k_slots + k]


def carrier_tracks(prev: IntArray, slip: npt.ArrayLike) -> IntArray:
    """(M,) track number of each row of a corrected table: a row continues the track of
    ``prev`` (the same satellite's row at the previous epoch, −1: none) unless its carrier
    slipped (``slip`` ≠ 0)."""
    prev = np.asarray(prev, dtype=np.int64)
    sl = np.asarray(slip) != 0
    out = np.empty(prev.size, dtype=np.int64)
    nt = 0
    for i in range(prev.size):  # rows are in epoch order: prev[i] < i
        p = prev[i]
        if p >= 0 and not sl[i]:
            out[i] = out[p]
        else:
            out[i] = nt
            nt += 1
    return out


def multipath_from_log(t_s: FloatArray, cmc_m: FloatArray, track: IntArray,
                       white_sigma_m: FloatArray, tau_s: float
                       ) -> tuple[float, float, int]:
    """The code multipath σ of a log from its code-minus-carrier (CMC), m.

    CMC = P − λΦ = (code multipath + white code noise) − (phase terms, mm) + 2I + N λ:
    along one carrier track the ambiguity is constant and the ionosphere changes by
    centimetres per minute, so its structure function over a lag L,

        D(L)/2 = E[(CMC(t+L) − CMC(t))²]/2 = σ_w² + σ_mp² (1 − exp(−L/τ)),

    separates the white noise (present at every lag; the datasheet's σ_w of each pair
    is subtracted, a constant c is left free for its error) from the Gauss–Markov
    multipath of correlation time τ.  Fitted by least squares over lags from one epoch
    to 3τ, each lag weighted by its number of pairs; differences beyond 8 robust σ of
    their lag (code outliers; differences scaled by their pairs' white σ) are left out.

    Args:
        t_s: (M,) row times; cmc_m: (M,) P − λΦ (NaN: missing); track: (M,) carrier
            track (:func:`carrier_tracks`); white_sigma_m: (M,) datasheet white σ.
        tau_s: the multipath correlation time, s.
    Returns:
        (σ_mp, c, pairs): the multipath σ (NaN when fewer than 200 pairs reach
        lags ≥ τ), the white-noise excess c (m², may be negative) and the number of
        pairs used.
    """
    ok = np.isfinite(cmc_m) & np.isfinite(white_sigma_m) & np.isfinite(t_s)
    idx = np.flatnonzero(ok)
    if idx.size < 10:
        return math.nan, math.nan, 0
    dt = float(np.median(np.diff(np.unique(np.round(t_s[idx], 3)))))
    if not dt > 0:
        return math.nan, math.nan, 0
    k_ep = np.round(t_s[idx] / dt).astype(np.int64)
    key = track[idx] * (int(k_ep.max() - k_ep.min()) + 2) + (k_ep - k_ep.min())
    order = np.argsort(key, kind="stable")
    key_s, row_s = key[order], idx[order]
    lags = np.unique(np.round(np.r_[1, 2, 4, 8, np.geomspace(max(dt, 0.5), 3 * tau_s, 12)
                                    / dt]).astype(np.int64))
    rows_a, rows_y, rows_w = [], [], []
    n_pairs = 0
    n_long = 0
    for lag in lags[lags >= 1]:
        j = np.searchsorted(key_s, key_s + lag)
        hit = (j < key_s.size)
        hit[hit] &= key_s[j[hit]] == key_s[hit] + lag
        a, b = row_s[hit], row_s[j[hit]]
        if a.size < 20:
            continue
        d = cmc_m[b] - cmc_m[a]
        zn = d / np.sqrt(white_sigma_m[a] ** 2 + white_sigma_m[b] ** 2)
        med = float(np.median(zn))
        mad = 1.4826 * float(np.median(np.abs(zn - med)))
        keep = np.abs(zn - med) <= 8.0 * max(mad, 1e-3)
        d, a, b = d[keep], a[keep], b[keep]
        y = 0.5 * float(np.mean(d * d)) - 0.5 * float(np.mean(white_sigma_m[a] ** 2
                                                              + white_sigma_m[b] ** 2))
        L = lag * dt
        rows_a.append([1.0, 1.0 - math.exp(-L / tau_s)])
        rows_y.append(y)
        rows_w.append(float(d.size))
        n_pairs += d.size
        if tau_s <= L:
            n_long += d.size
    if len(rows_y) < 3 or n_long < 200:
        return math.nan, math.nan, n_pairs
    A = np.asarray(rows_a)
    w = np.sqrt(np.asarray(rows_w))
    sol = np.linalg.lstsq(A * w[:, None], np.asarray(rows_y) * w, rcond=None)[0]
    return math.sqrt(max(float(sol[1]), 0.0)), float(sol[0]), n_pairs


__all__ = ["NPAR", "assign_slots", "carrier_tracks", "decay", "multipath_from_log", "n_bias",
           "prepare_rows", "reset", "rows_into"]
