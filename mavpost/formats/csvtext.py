"""Fast CSV text of numeric tables: floats as the shortest text that reads back bit-exact.

Every table mavpost writes as CSV (solution CSV, the filter's measurement records) goes
through :func:`write_csv`.  Text is what a user's tools read, so no precision is dropped:

* a float64 is written as the **shortest** decimal that a correctly rounding reader
  (Python's ``float``, C's ``strtod``, pandas with ``float_precision="round_trip"``)
  turns back into the same 64 bits, in Python's ``repr`` layout: positional for
  1e-4 ≤ |x| < 1e16 (``5.0``, ``0.000123``, ``1398778440.01``), else ``1.5e-05``,
  ``1e+16``; ``nan``, ``inf``, ``-inf``, ``-0.0``.  float32 and smaller floats are
  widened to float64 first (exact), so they read back exactly as float64.
* integers as decimal integers, booleans as ``True``/``False``, text as it is (quoted,
  with ``"`` doubled, only when it holds a comma, a quote or a line break), missing text
  (None, NaN) as ``nan``.  One ``\\n`` ends each line, the header is the first line.

The layout is what ``pandas.DataFrame.to_csv(index=False, na_rep="nan",
lineterminator="\\n")`` writes; this module exists because that takes 12 s for the
sample flight's two tables (82 000 × 40 and 38 000 × 9), most of it numpy's per-value
``astype(str)``, against well under a second here.  No well-kept library writes CSV
from numpy columns with exact shortest floats without a large new dependency (pyarrow,
polars), and Python's own ``repr`` costs about 3 µs a value on a small machine.

How the shortest decimal is found (compiled, :func:`format_floats`): with E = ⌊log10|x|⌋,
the candidate of p significant digits is N = round(|x|·10^(p−1−E)); it reads back as x
exactly when |N − |x|·10^s| (s = p−1−E) is below half the gap between x and its
neighbouring doubles, scaled by 10^s (a quarter gap below a power of two).  |x|·10^s is
computed in double-double arithmetic (Dekker's exact product; 10^k from exact integer
fractions at import), relative error below 2^-100; a candidate within 2^-90 of the
boundary, values outside 1e-250 ≤ |x| < 1e250 and subnormals are left to Python's
``repr`` instead (never met in navigation tables).  p = 17 always reads back (Matula); the
smallest p that does is found from p = 16 down (trailing zeros first, then a bisection, as
reading back is monotone in p for the nearest candidate), and among the decimals of that
length the nearest to x is the one written (an exact tie to the even one), which is
``repr``'s choice.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt
from numba import njit

from mavpost.fileio import atomic_output

_KMAX = 290
"""Powers of ten 10^k for |k| ≤ _KMAX are tabulated (|x| in [1e-250, 1e250) needs ≤ 266)."""
_CELL = 24
"""Bytes a float's text can take: sign, 17 digits, point, 'e-123'."""
_CHUNK_ROWS = 8192
"""Rows formatted at once (bounds the memory of the text buffers)."""


def _pow10_table() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """10^k = hi[k + _KMAX] + lo[k + _KMAX] in double-double, for |k| ≤ _KMAX.

    Exact integer arithmetic (Python's int division rounds correctly): for k ≥ 0,
    hi = 10^k rounded and lo = 10^k − hi; for k < 0, hi = 1/10^j rounded (j = −k) and
    lo = (1 − hi·10^j)/10^j with hi = m/2^s as an exact fraction."""
    hi = np.empty(2 * _KMAX + 1)
    lo = np.empty(2 * _KMAX + 1)
    for k in range(-_KMAX, _KMAX + 1):
        if k >= 0:
            p = 10 ** k
            h = float(p)
            hi[k + _KMAX], lo[k + _KMAX] = h, float(p - int(h))
        else:
            q = 10 ** -k
            h = 1 / q
            m, s = h.as_integer_ratio()  # h = m / s exactly, s a power of two
            hi[k + _KMAX], lo[k + _KMAX] = h, (s - m * q) / (s * q)
    return hi, lo


_P_HI, _P_LO = _pow10_table()


@njit(cache=True)
def _two_prod(a: float, b: float) -> tuple[float, float]:
    """a·b = p + e exactly (Dekker, no fused multiply-add needed)."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


@njit(cache=True)
def _check(x: float, p: int, e10: int, half_gap_up: float, half_gap_down: float,
           p_hi: npt.NDArray[np.float64], p_lo: npt.NDArray[np.float64]) -> tuple[int, int]:
    """(status, N): N = round(x·10^(p−1−e10)); status 1 when N·10^-(p−1−e10) reads back
    as x, 0 when not, -1 when too close to the boundary to tell.  x > 0; the half gaps
    are those of x to its neighbours (unscaled)."""
    k = p - 1 - e10 + _KMAX
    ph = p_hi[k]
    h, e = _two_prod(x, ph)
    e += x * p_lo[k]
    s = h + e
    lo = e - (s - h)
    h = s
    fl = math.floor(h)
    fh = h - fl
    a = fh + lo  # frac = a + b exactly (two-sum)
    bb = a - fh
    b = (fh - (a - bb)) + (lo - bb)
    r = math.floor(a + 0.5)
    n = fl + r
    if b == 0.0 and r - a == 0.5 and n % 2 == 1:  # an exact tie: to even, as repr does
        r -= 1
        n -= 1
    d = (r - a) - b  # N − x·10^s
    gap = (half_gap_up if d > 0 else half_gap_down) * ph
    tol = 8.0e-28 * ph * x  # 2^-90 of x·10^s
    ad = abs(d)
    if ad < gap - tol:
        return 1, n
    if ad > gap + tol:
        return 0, n
    return -1, n


_P10_INT = np.array([10 ** k for k in range(19)], dtype=np.int64)
"""10^k as integers, k = 0..18 (digit counts by comparison, not by division)."""
_LOG10_2 = 0.30102999566398120
_P2_OFF = 1022
_P2 = np.ldexp(1.0, np.arange(-_P2_OFF, 1024))
"""2^k for k = −1022..1023 (exact; a look-up is much faster than ``ldexp`` compiled)."""


@njit(cache=True)
def _ndigits(n: int) -> int:
    """Decimal digits of n ≥ 0."""
    c = 1
    while c < 19 and n >= _P10_INT[c]:
        c += 1
    return c


@njit(cache=True)
def _shortest(x: float, p_hi: npt.NDArray[np.float64],
              p_lo: npt.NDArray[np.float64]) -> tuple[int, int, int]:
    """(N, p, E) with x = N·10^(E−p+1) the shortest exact decimal of x > 0 (N has p
    digits); p = 0 when it must be left to Python."""
    m, ex = math.frexp(x)  # x = m·2^ex, 0.5 ≤ m < 1
    # ⌊log10 x⌋ is ⌊(ex − 1)·log10 2⌋ or one more; the exact comparisons below decide
    e10 = math.floor((ex - 1) * _LOG10_2)
    if x < p_hi[e10 + _KMAX] or (x == p_hi[e10 + _KMAX] and p_lo[e10 + _KMAX] > 0.0):
        e10 -= 1
    elif x > p_hi[e10 + 1 + _KMAX] or (x == p_hi[e10 + 1 + _KMAX]
                                       and p_lo[e10 + 1 + _KMAX] <= 0.0):
        e10 += 1
    up = _P2[ex - 54 + _P2_OFF]  # half the gap to the next double, 2^(ex−54)
    down = up * 0.5 if m == 0.5 else up
    st, n = _check(x, 16, e10, up, down, p_hi, p_lo)
    if st < 0:
        return 0, 0, 0
    if st == 0:
        st, n = _check(x, 17, e10, up, down, p_hi, p_lo)
        if st != 1:
            return 0, 0, 0
        p = 17
    else:
        p = 16
        while n % 10 == 0 and p > 1:
            n //= 10
            p -= 1
        if p > 1:  # the nearest shorter one may still read back: bisect below p
            lo_p, hi_p = 1, p  # hi_p reads back, with n
            st, m1 = _check(x, p - 1, e10, up, down, p_hi, p_lo)
            if st < 0:
                return 0, 0, 0
            if st == 1:
                hi_p, n = p - 1, m1
                while lo_p < hi_p:
                    mid = (lo_p + hi_p) // 2
                    st, mn = _check(x, mid, e10, up, down, p_hi, p_lo)
                    if st < 0:
                        return 0, 0, 0
                    if st == 1:
                        hi_p, n = mid, mn
                    else:
                        lo_p = mid + 1
                p = hi_p
                while n % 10 == 0 and p > 1:
                    n //= 10
                    p -= 1
    nd = _ndigits(n)
    if nd > p:  # rounded up to 10^p: one digit more, one decade up
        n //= 10
        e10 += 1
    return n, p, e10


@njit(cache=True)
def _put_int(buf: npt.NDArray[np.uint8], pos: int, n: int, nd: int) -> int:
    """Write the nd decimal digits of n ≥ 0 at buf[pos:] (leading zeros up to nd);
    returns the new end."""
    u = np.uint64(n)  # unsigned: division by a constant compiles to a multiplication
    hundred, ten = np.uint64(100), np.uint64(10)
    i = pos + nd
    while i - pos >= 2:
        q = u // hundred
        r = u - hundred * q
        rq = r // ten
        buf[i - 2] = np.uint8(48 + rq)
        buf[i - 1] = np.uint8(48 + (r - ten * rq))
        u = q
        i -= 2
    if i > pos:
        buf[pos] = np.uint8(48 + u % ten)
    return pos + nd


@njit(cache=True)
def _put_text(buf: npt.NDArray[np.uint8], pos: int, text: bytes) -> int:
    for i in range(len(text)):
        buf[pos + i] = text[i]
    return pos + len(text)


@njit(cache=True)
def _format_floats(x: npt.NDArray[np.float64], buf: npt.NDArray[np.uint8],
                   ends: npt.NDArray[np.int64], p_hi: npt.NDArray[np.float64],
                   p_lo: npt.NDArray[np.float64], null: bool) -> int:
    """Shortest round-trip text of each x[i] into buf, back to back; ends[i] is where
    value i's text ends; ``null``: NaN and ±inf as ``null`` (JSON).  Returns the index of
    the first value left to Python, or -1."""
    pos = 0
    digits = np.empty(20, np.uint8)
    for i in range(len(x)):
        v = x[i]
        if null and not math.isfinite(v):
            pos = _put_text(buf, pos, b"null")
        elif v != v:
            pos = _put_text(buf, pos, b"nan")
        elif v == 0.0:
            pos = _put_text(buf, pos, b"-0.0" if math.copysign(1.0, v) < 0 else b"0.0")
        elif math.isinf(v):
            pos = _put_text(buf, pos, b"inf" if v > 0 else b"-inf")
        else:
            a = abs(v)
            if not 1e-250 <= a < 1e250:
                return i
            n, p, e10 = _shortest(a, p_hi, p_lo)
            if p == 0:
                return i
            if v < 0:
                buf[pos] = 45  # '-'
                pos += 1
            _put_int(digits, 0, n, p)
            if -4 <= e10 < 16:
                if e10 >= 0:
                    for j in range(e10 + 1):
                        buf[pos] = digits[j] if j < p else 48
                        pos += 1
                    buf[pos] = 46  # '.'
                    pos += 1
                    if p <= e10 + 1:
                        buf[pos] = 48
                        pos += 1
                    else:
                        for j in range(e10 + 1, p):
                            buf[pos] = digits[j]
                            pos += 1
                else:
                    buf[pos] = 48
                    buf[pos + 1] = 46
                    pos += 2
                    for _ in range(-e10 - 1):
                        buf[pos] = 48
                        pos += 1
                    for j in range(p):
                        buf[pos] = digits[j]
                        pos += 1
            else:
                buf[pos] = digits[0]
                pos += 1
                if p > 1:
                    buf[pos] = 46
                    pos += 1
                    for j in range(1, p):
                        buf[pos] = digits[j]
                        pos += 1
                buf[pos] = 101  # 'e'
                buf[pos + 1] = 45 if e10 < 0 else 43
                pos += 2
                ae = abs(e10)
                pos = _put_int(buf, pos, ae, max(2, _ndigits(ae)))
        ends[i] = pos
    return -1


@njit(cache=True)
def _format_ints(x: npt.NDArray[np.int64], buf: npt.NDArray[np.uint8],
                 ends: npt.NDArray[np.int64]) -> None:
    """Decimal text of each x[i] into buf, back to back; ends[i] where value i ends."""
    pos = 0
    for i in range(len(x)):
        v = x[i]
        if v < 0:
            buf[pos] = 45
            pos += 1
            if v == -9223372036854775808:
                pos = _put_text(buf, pos, b"9223372036854775808")
                ends[i] = pos
                continue
            v = -v
        pos = _put_int(buf, pos, v, _ndigits(v))
        ends[i] = pos


@njit(cache=True)
def _join_rows(blob: npt.NDArray[np.uint8], starts: npt.NDArray[np.int64],
               ends: npt.NDArray[np.int64], pieces: npt.NDArray[np.uint8],
               piece_ends: npt.NDArray[np.int64], out: npt.NDArray[np.uint8],
               row_ends: npt.NDArray[np.int64]) -> int:
    """Lay the cells (rows × columns, cell [i, j] = blob[starts[i, j]:ends[i, j]]) out
    row by row into out, piece j before cell j and piece m after the last (a CSV line:
    "", ",", ..., "\n"); row_ends[i] is where row i ends.  Returns the bytes written."""
    n, m = starts.shape
    pos = 0
    for i in range(n):
        for j in range(m + 1):
            for k in range(piece_ends[j - 1] if j > 0 else 0, piece_ends[j]):
                out[pos] = pieces[k]
                pos += 1
            if j < m:
                for k in range(starts[i, j], ends[i, j]):
                    out[pos] = blob[k]
                    pos += 1
        row_ends[i] = pos
    return pos


def format_floats(x: npt.ArrayLike) -> list[str]:
    """The text :func:`write_csv` writes for each value of ``x`` (floats), as strings."""
    blob, ends = _float_cells(np.asarray(x, dtype=np.float64).ravel(), False)
    starts = np.concatenate([[0], ends[:-1]]).astype(np.int64)
    return [blob[s:e].tobytes().decode("ascii") for s, e in zip(starts, ends, strict=True)]


def _float_cells(x: npt.NDArray[np.float64], null: bool) -> tuple[npt.NDArray[np.uint8],
                                                                   npt.NDArray[np.int64]]:
    x = np.ascontiguousarray(x, dtype=np.float64)
    buf = np.empty(len(x) * _CELL, np.uint8)
    ends = np.empty(len(x), np.int64)
    first = _format_floats(x, buf, ends, _P_HI, _P_LO, null)
    if first < 0:
        return buf, ends
    return _text_cells([  # rare: exotic magnitudes
        "null" if null and not math.isfinite(v) else repr(v) for v in x.tolist()])


def _int_cells(x: npt.NDArray[Any]) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    if x.dtype == np.uint64 and len(x) and int(x.max()) > np.iinfo(np.int64).max:
        return _text_cells([str(v) for v in x.tolist()])
    v = np.ascontiguousarray(x, dtype=np.int64)
    buf = np.empty(len(v) * 21, np.uint8)
    ends = np.empty(len(v), np.int64)
    _format_ints(v, buf, ends)
    return buf, ends


def _quote(s: str) -> str:
    if any(c in s for c in ',"\n\r'):
        return '"' + s.replace('"', '""') + '"'
    return s


def _text(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "nan"
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return _quote(str(v))


def _text_cells(texts: list[str]) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    enc = [t.encode("utf-8") for t in texts]
    ends = np.cumsum(np.fromiter(map(len, enc), np.int64, len(enc)))
    return np.frombuffer(b"".join(enc), np.uint8), ends


@njit(cache=True)
def _gather(ublob: npt.NDArray[np.uint8], uends: npt.NDArray[np.int64],
            codes: npt.NDArray[np.int64], buf: npt.NDArray[np.uint8],
            ends: npt.NDArray[np.int64]) -> None:
    """Cell i = the text of value codes[i] (ublob[uends[c-1]:uends[c]]), back to back."""
    pos = 0
    for i in range(len(codes)):
        c = codes[i]
        for k in range(uends[c - 1] if c > 0 else 0, uends[c]):
            buf[pos] = ublob[k]
            pos += 1
        ends[i] = pos


def _coded_cells(codes: npt.NDArray[np.int64], texts: list[str]) -> tuple[
        npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """Cells of a column of few distinct values: codes[i] indexes ``texts``."""
    ublob, uends = _text_cells(texts)
    lens = np.diff(uends, prepend=0)
    codes = np.ascontiguousarray(codes, dtype=np.int64)
    buf = np.empty(int(lens[codes].sum()) if len(codes) else 0, np.uint8)
    ends = np.empty(len(codes), np.int64)
    _gather(np.ascontiguousarray(ublob), uends, codes, buf, ends)
    return buf, ends


def _cells(col: Any, js: bool = False) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """Text of one column chunk: (bytes back to back, end of each value); ``js``: as JSON
    values (non-finite floats null, booleans true/false, anything else a string)."""
    a = np.asarray(col)
    if a.dtype.kind == "f":
        return _float_cells(a.astype(np.float64, copy=False), js)
    if a.dtype.kind == "b":
        return _coded_cells(a.astype(np.int64), ["false", "true"] if js else ["False", "True"])
    if a.dtype.kind in "iu":
        return _int_cells(a)
    if js:
        return _text_cells([json.dumps(str(v), ensure_ascii=False) for v in a.tolist()])
    import pandas as pd  # its factorize is the fast way to code a text column

    codes, uniques = pd.factorize(a, use_na_sentinel=True)
    texts = [_text(v) for v in uniques.tolist()] + ["nan"]
    return _coded_cells(np.where(codes < 0, len(texts) - 1, codes), texts)


def _columns(table: Any) -> dict[str, Any]:
    """Name → column values of a DataFrame or a mapping of arrays."""
    if isinstance(table, Mapping):
        return {str(k): v for k, v in table.items()}
    return {str(c): table[c].to_numpy() for c in table.columns}


def write_csv_to(f: IO[bytes], table: Any) -> None:
    """Write ``table`` (a DataFrame or a mapping name → 1-D array, equal lengths) as CSV
    text (layout: module docstring) to the binary file ``f``."""
    cols = _columns(table)
    names = list(cols)
    f.write((",".join(_quote(c) for c in names) + "\n").encode("utf-8"))
    if not names:
        return
    n = len(next(iter(cols.values())))
    if any(len(v) != n for v in cols.values()):
        raise ValueError("the columns of a CSV table must have equal lengths")
    arrays = [v if isinstance(v, np.ndarray) else np.asarray(v) for v in cols.values()]
    pieces = ["", *[","] * (len(arrays) - 1), "\n"]
    for lo in range(0, n, _CHUNK_ROWS):
        out, _ = _chunk_text(arrays, lo, min(n, lo + _CHUNK_ROWS), pieces, False)
        f.write(out.data)


def _chunk_text(arrays: list[npt.NDArray[Any]], lo: int, hi: int, pieces: list[str],
                js: bool) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """Rows lo:hi of the columns laid out with the pieces around the cells (see
    _join_rows): the text and where each row ends."""
    parts = [_cells(a[lo:hi], js) for a in arrays]
    sizes = np.array([e[-1] for _, e in parts], np.int64)
    base = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    blob = np.concatenate([b[:size] for (b, _), size in zip(parts, sizes, strict=True)])
    ends = np.stack([e + b0 for (_, e), b0 in zip(parts, base, strict=True)])
    starts = np.empty_like(ends)
    starts[:, 0] = base
    starts[:, 1:] = ends[:, :-1]
    pblob, pends = _text_cells(pieces)
    out = np.empty(int(sizes.sum()) + (hi - lo) * int(pends[-1]), np.uint8)
    row_ends = np.empty(hi - lo, np.int64)
    # row-major offsets: the join reads each row's cells from one cache line
    used = _join_rows(blob, np.ascontiguousarray(starts.T), np.ascontiguousarray(ends.T),
                      np.ascontiguousarray(pblob), pends, out, row_ends)
    return out[:used], row_ends


def template_rows(pieces: list[str], columns: list[Any]) -> list[bytes]:
    """One text per row: ``pieces[0] + v0 + pieces[1] + v1 + ... + pieces[m]`` with the
    values of the m ``columns`` (1-D arrays, equal lengths) as JSON values: the text of
    ``json.dumps`` (floats the shortest exact text, NaN and ±inf ``null``), e.g. the
    pieces ``['{"a":', ',"b":[', ']}']`` give JSON objects."""
    if len(pieces) != len(columns) + 1:
        raise ValueError("template_rows needs one piece more than columns")
    arrays = [np.asarray(c) for c in columns]
    n = len(arrays[0]) if arrays else 0
    out: list[bytes] = []
    for lo in range(0, n, _CHUNK_ROWS):
        text, row_ends = _chunk_text(arrays, lo, min(n, lo + _CHUNK_ROWS), pieces, True)
        raw = text.tobytes()
        starts = [0, *row_ends[:-1].tolist()]
        out += [raw[a:b] for a, b in zip(starts, row_ends.tolist(), strict=True)]
    return out


def json_rows(table: Any) -> list[bytes]:
    """Each row of ``table`` (a DataFrame or a mapping name → 1-D array) as the compact
    JSON object ``json.dumps(row, separators=(",", ":"), ensure_ascii=False)`` gives,
    UTF-8 (floats the shortest exact text, NaN and ±inf ``null``, other values than
    numbers and booleans as strings)."""
    cols = _columns(table)
    keys = [json.dumps(k, ensure_ascii=False) for k in cols]
    if not keys:
        n = len(table) if hasattr(table, "__len__") and not isinstance(table, Mapping) else 0
        return [b"{}"] * n
    pieces = ["{" + keys[0] + ":", *["," + k + ":" for k in keys[1:]], "}"]
    return template_rows(pieces, list(cols.values()))


def write_csv(path: str | Path, table: Any) -> Path:
    """Write ``table`` as CSV (layout: module docstring) atomically: under a temporary
    name beside ``path``, renamed onto it when complete (nothing is left on an error or
    Ctrl-C).  Returns ``path`` as a Path."""
    target = Path(path)
    with atomic_output(target) as tmp, open(tmp, "wb") as f:
        write_csv_to(f, table)
    return target
