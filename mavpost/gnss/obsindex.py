"""The observation index: integer epoch, satellite, signal, track and interval ids.

Computed once per observation table (:func:`observation_index`) and carried with the
observations, so that no step re-derives epochs from float times or re-encodes the
satellite and signal strings row by row.

* **epoch**: rows whose time tags agree within 1 µs share an epoch; epochs are numbered
  in time order.
* **satellite / signal**: rank among the sorted distinct ids (so code order is string
  order); :class:`SignalCodes`.
* **interval**: two observations of one satellite and signal with a phase at
  *consecutive* epochs of the table, at most ``max_gap_s`` apart
  (:func:`phase_intervals`); ``prev[row]`` is the earlier row of the interval ending at
  ``row`` (−1: none).
* **track**: a continuous lock arc: consecutive intervals of one satellite and signal,
  broken where an interval is missing (gap, missing phase) or the later row is flagged
  as a slip.  ``track[row]`` is −1 for rows without a phase.

Written here (numpy, no library does this on a long-form table).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.gnss._median import sort_by

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


def epoch_index(t_gps_s: npt.ArrayLike) -> tuple[IntArray, FloatArray]:
    """Epoch number of each time tag (equal within 1 µs) and the sorted epoch times."""
    t = np.asarray(t_gps_s, dtype=np.float64)
    key = np.round(t * 1e6).astype(np.int64)
    if key.size and bool(np.all(key[1:] >= key[:-1])):  # sorted: no sort needed
        new = np.empty(key.size, dtype=bool)
        new[0] = True
        np.not_equal(key[1:], key[:-1], out=new[1:])
        return (np.cumsum(new) - 1).astype(np.int64), t[new]
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    return inv.astype(np.int64).ravel(), t[first]


def codes_of(values: npt.ArrayLike) -> tuple[IntArray, npt.NDArray[np.str_]]:
    """Rank of each value among the sorted distinct values (as strings), and those."""
    codes, uniq = pd.factorize(np.asarray(values))
    if codes.size and codes.min() < 0:  # missing values: a code of their own
        codes, uniq = pd.factorize(np.asarray(values), use_na_sentinel=False)
    names = np.asarray(uniq, dtype=object).astype(str)
    order = np.argsort(names, kind="stable")
    rank = np.empty(order.size, dtype=np.int64)
    rank[order] = np.arange(order.size)
    return rank[codes], names[order]


@dataclass(frozen=True)
class SignalCodes:
    """Integer codes of the satellite and the signal of each row of a table.

    ``sat``/``sig``: (N,) index into ``sat_ids``/``signals``, the distinct values in
    sorted order.
    """

    sat: IntArray
    sig: IntArray
    sat_ids: npt.NDArray[np.str_]
    signals: npt.NDArray[np.str_]

    @property
    def key(self) -> IntArray:
        """(N,) one integer per (satellite, signal) pair, in the order of the pairs."""
        return self.sat * len(self.signals) + self.sig

    @property
    def systems(self) -> npt.NDArray[np.str_]:
        """System letter of each of ``sat_ids``."""
        return self.sat_ids.astype("U1")

    def take(self, pos: IntArray) -> SignalCodes:
        """The codes of the rows ``pos`` (same ``sat_ids``/``signals``)."""
        return SignalCodes(self.sat[pos], self.sig[pos], self.sat_ids, self.signals)


def signal_codes(obs: pd.DataFrame) -> SignalCodes:
    """The satellite and signal codes of the rows of ``obs``."""
    sat, sat_ids = codes_of(obs["sat"].to_numpy())
    sig, signals = codes_of(obs["signal"].to_numpy())
    return SignalCodes(sat, sig, sat_ids, signals)


@dataclass(frozen=True)
class Intervals:
    """Consecutive phase observations of one satellite and signal.

    ``cur``/``prev``: (M,) row positions of the later and earlier observation,
    ``dt``: (M,) seconds, ``ep``: (M,) index of the later epoch, ``t_epoch`` the epoch
    times, ``trk``: (M,) (satellite, signal) pair number; sorted by pair, then epoch.
    """

    cur: IntArray
    prev: IntArray
    dt: FloatArray
    ep: IntArray
    t_epoch: FloatArray
    trk: IntArray


def phase_intervals(obs: pd.DataFrame, max_gap_s: float, need: str = "cp_cyc",
                    codes: SignalCodes | None = None, epochs: IntArray | None = None,
                    t_epoch: FloatArray | None = None) -> Intervals:
    """Intervals between consecutive epochs (of the table) with ``need`` finite at both.

    ``codes``, ``epochs``/``t_epoch``: the codes and epoch ids of ``obs`` when known."""
    if epochs is None or t_epoch is None:
        epochs, t_epoch = epoch_index(obs["t_gps_s"].to_numpy())
    ok = np.isfinite(obs[need].to_numpy(dtype=np.float64))
    idx = np.flatnonzero(ok)
    tr = codes if codes is not None else signal_codes(obs)
    key = pd.factorize(tr.key[idx])[0]  # pairs numbered in order of appearance
    order = sort_by(key, epochs[idx])
    rows = idx[order]
    k = key[order]
    e = epochs[rows]
    same = (k[1:] == k[:-1]) & (e[1:] == e[:-1] + 1)
    cur, prev, trk = rows[1:][same], rows[:-1][same], k[1:][same]
    dt = t_epoch[epochs[cur]] - t_epoch[epochs[prev]]
    keep = dt <= max_gap_s
    return Intervals(cur[keep], prev[keep], dt[keep], epochs[cur[keep]], t_epoch,
                     trk[keep].astype(np.int64))


@dataclass(frozen=True)
class ObservationIndex:
    """Integer ids of every row of an observation table (N rows, E epochs).

    Attributes:
        epoch: (N,) epoch id of each row.
        t_epoch_s: (E,) epoch time tags (receiver time, GPS s), ascending.
        codes: satellite and signal codes (:class:`SignalCodes`).
        prev: (N,) row of the previous epoch's phase of the same satellite and signal
            when the two form a continuous interval (no slip flagged on the row, gap
            ≤ ``max_gap_s``), else −1.
        track: (N,) lock-arc id (−1 without phase); rows of one track are one
            satellite and signal at consecutive epochs without a slip.
        slip: (N,) slip reason bits the tracks were broken at (0: none).
        max_gap_s: the longest interval allowed.
    """

    epoch: IntArray
    t_epoch_s: FloatArray
    codes: SignalCodes
    prev: IntArray
    track: IntArray
    slip: npt.NDArray[np.uint8]
    max_gap_s: float

    def __len__(self) -> int:
        return len(self.epoch)

    @property
    def n_epochs(self) -> int:
        """Number of epochs E."""
        return len(self.t_epoch_s)

    def epoch_of(self, t_gps_s: npt.ArrayLike, tol_s: float = 1e-6) -> IntArray:
        """Epoch id of each time (−1 where no epoch lies within ``tol_s``)."""
        t = np.atleast_1d(np.asarray(t_gps_s, dtype=np.float64))
        te = self.t_epoch_s
        if te.size == 0:
            return np.full(t.size, -1, dtype=np.int64)
        j = np.clip(np.searchsorted(te, t), 1, max(te.size - 1, 1))
        j0 = np.maximum(j - 1, 0)
        best = np.where(np.abs(te[j0] - t) <= np.abs(te[np.minimum(j, te.size - 1)] - t),
                        j0, np.minimum(j, te.size - 1))
        return np.where(np.abs(te[best] - t) <= tol_s, best, -1).astype(np.int64)


def observation_index(obs: pd.DataFrame, slip_reasons: npt.ArrayLike | None = None,
                      max_gap_s: float = 120.0, codes: SignalCodes | None = None
                      ) -> ObservationIndex:
    """The :class:`ObservationIndex` of ``obs`` (:data:`~mavpost.log.GNSS_OBS`).

    Args:
        obs: observation table (any row order; epochs are numbered in time order).
        slip_reasons: (N,) slip bits per row (e.g.
            :attr:`~mavpost.gnss.slips.SlipResult.reasons`); a flagged row starts a
            new track.  None: tracks break only at gaps.
        max_gap_s: longest interval within a track, s.
        codes: the :class:`SignalCodes` of ``obs`` when already computed.
    """
    n = len(obs)
    ep, t_ep = epoch_index(obs["t_gps_s"].to_numpy())
    tr = codes if codes is not None else signal_codes(obs)
    iv = phase_intervals(obs, max_gap_s, "cp_cyc", tr, ep, t_ep)
    slip = (np.zeros(n, dtype=np.uint8) if slip_reasons is None
            else np.asarray(slip_reasons, dtype=np.uint8).reshape(n))
    prev = np.full(n, -1, dtype=np.int64)
    ok = slip[iv.cur] == 0
    prev[iv.cur[ok]] = iv.prev[ok]
    # Track ids: rows with phase in (pair, epoch) order, new track unless continuous.
    has_cp = np.flatnonzero(np.isfinite(obs["cp_cyc"].to_numpy(dtype=np.float64)))
    order = has_cp[sort_by(tr.key[has_cp], ep[has_cp])]
    new = prev[order] < 0
    track = np.full(n, -1, dtype=np.int64)
    track[order] = np.cumsum(new) - 1
    return ObservationIndex(ep, t_ep, tr, prev, track, slip, float(max_gap_s))
