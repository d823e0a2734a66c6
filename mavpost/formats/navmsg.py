"""Broadcast navigation message decoding: GPS/QZSS LNAV subframes, Galileo I/NAV words.

Receivers that log raw navigation bits (u-blox RXM-SFRBX/RXM-SFRB, and others) give
the subframes as received; turning them into :data:`mavpost.log.EPHEMERIS` rows is
written here by hand because the framing libraries stop at the bits: pyubx2 parses
a UBX frame into its 32-bit words but does not check LNAV parity, assemble
subframes 1–3 by issue of data, or scale the fields.  Field positions and scale
factors follow IS-GPS-200 (§20.3.3, LNAV; QZSS IS-QZSS-PNT uses the same layout)
and the Galileo OS SIS ICD (§4.3.5, I/NAV word types 1–5).

The module depends on nothing but numpy/pandas so that any reader in
:mod:`mavpost.formats` can use it.  Bit positions in this file are the ICDs' own:
1-based, counted from the first transmitted bit (GPS: of the 300-bit subframe
including parity; Galileo: of the 128-bit data word).

Times in the rows are continuous GPS seconds (:mod:`mavpost.geo.time`).  A
broadcast time of week is placed in the week that puts it nearest to the
receiver's time of reception, so no broadcast week number is needed; the ``week``
column is then the (continuous) GPS week that goes with ``toe``, as RINEX writes it
for GPS and Galileo.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from mavpost.geo.time import SECONDS_PER_WEEK
from mavpost.log import EPHEMERIS

GPS_PI = 3.1415926535898
"""The value of π that IS-GPS-200 prescribes for semicircle conversion."""

_URA_M = (2.4, 3.4, 4.85, 6.85, 9.65, 13.65, 24.0, 48.0, 96.0, 192.0, 384.0, 768.0,
          1536.0, 3072.0, 6144.0, np.nan)
"""URA index → nominal URA, metres (IS-GPS-200 §20.3.3.3.1.3); 15 = no accuracy prediction."""

# Parity (IS-GPS-200 Table 20-XIV): which of D29*/D30* starts the sum, data bits d1..d24 in it.
_PARITY = (
    (29, (1, 2, 3, 5, 6, 10, 11, 12, 13, 14, 17, 18, 20, 23)),
    (30, (2, 3, 4, 6, 7, 11, 12, 13, 14, 15, 18, 19, 21, 24)),
    (29, (1, 3, 4, 5, 7, 8, 12, 13, 14, 15, 16, 19, 20, 22)),
    (30, (2, 4, 5, 6, 8, 9, 13, 14, 15, 16, 17, 20, 21, 23)),
    (30, (1, 3, 5, 6, 7, 9, 10, 14, 15, 16, 17, 18, 21, 22, 24)),
    (29, (3, 5, 6, 8, 9, 10, 11, 13, 15, 19, 22, 23, 24)),
)
_PARITY_MASKS = tuple((s, sum(1 << (24 - i) for i in idx)) for s, idx in _PARITY)


def nearest_time(sow: float, t_near_gps_s: float, period: float = SECONDS_PER_WEEK) -> float:
    """Continuous GPS time of a seconds-of-week value, in the week nearest ``t_near_gps_s``.

    With ``period`` another cycle (a day, s): ``sow`` shifted by whole periods to within
    half a period of ``t_near_gps_s``.
    """
    week = np.round((t_near_gps_s - sow) / period)
    return float(week * period + sow)


# --- bit fields -------------------------------------------------------------------


def _u(x: int, nbits: int, start: int, length: int) -> int:
    """Unsigned field of ``length`` bits at 1-based ``start`` in the ``nbits``-bit int ``x``."""
    return (x >> (nbits - start - length + 1)) & ((1 << length) - 1)


def _s(x: int, nbits: int, start: int, length: int) -> int:
    """Two's-complement field (see :func:`_u`)."""
    v = _u(x, nbits, start, length)
    return v - (1 << length) if v >> (length - 1) else v


def _u2(x: int, nbits: int, s1: int, l1: int, s2: int, l2: int) -> int:
    """Unsigned field split in two parts (MSBs at ``s1``, LSBs at ``s2``)."""
    return (_u(x, nbits, s1, l1) << l2) | _u(x, nbits, s2, l2)


def _s2(x: int, nbits: int, s1: int, l1: int, s2: int, l2: int) -> int:
    v = _u2(x, nbits, s1, l1, s2, l2)
    n = l1 + l2
    return v - (1 << n) if v >> (n - 1) else v


# --- GPS LNAV ---------------------------------------------------------------------


def lnav_parity_ok(word30: int, d29_star: int, d30_star: int) -> bool:
    """Check the 6 parity bits of one 30-bit LNAV word as transmitted.

    Args:
        word30: the word, first transmitted bit as bit 29, parity in bits 5..0.
        d29_star, d30_star: the last two bits of the previous word (0 or 1).
    """
    data = (word30 >> 6) & 0xFFFFFF
    if d30_star:
        data ^= 0xFFFFFF  # source data bits d1..d24
    for k, (which, mask) in enumerate(_PARITY_MASKS):
        p = (d29_star if which == 29 else d30_star) ^ (bin(data & mask).count("1") & 1)
        if p != (word30 >> (5 - k)) & 1:
            return False
    return True


def lnav_subframe_from_words30(words30: Sequence[int],
                               d29d30_star: Sequence[int]) -> int | None:
    """Check parity of 10 transmitted 30-bit words and return the 300-bit subframe.

    Args:
        words30: 10 words as transmitted (data possibly inverted by D30*).
        d29d30_star: for each word, the two bits ``(D29* << 1) | D30*`` that precede it.
    Returns:
        the subframe as a 300-bit int with the data bits restored (not inverted) and
        the parity bits kept in place, or None when any word fails its parity check.
    """
    if len(words30) != 10 or len(d29d30_star) != 10:
        return None
    out = 0
    for w, d in zip(words30, d29d30_star, strict=True):
        w &= 0x3FFFFFFF
        d29, d30 = (d >> 1) & 1, d & 1
        if not lnav_parity_ok(w, d29, d30):
            return None
        if d30:
            w ^= 0xFFFFFF << 6
        out = (out << 30) | w
    if _u(out, 300, 1, 8) != 0x8B:
        return None
    return out


def lnav_subframe_from_data24(words24: Sequence[int]) -> int | None:
    """Build the 300-bit subframe from 10 words of 24 data bits (parity already stripped
    and checked by the receiver, e.g. u-blox RXM-SFRB); parity positions are zero.

    Returns None when the TLM preamble is absent.
    """
    if len(words24) != 10:
        return None
    out = 0
    for w in words24:
        out = (out << 30) | ((w & 0xFFFFFF) << 6)
    if _u(out, 300, 1, 8) != 0x8B:
        return None
    return out


def lnav_subframe_id(sf: int) -> int:
    """Subframe ID (1..5) from the HOW of a 300-bit subframe."""
    return _u(sf, 300, 50, 3)


def lnav_tow_s(sf: int) -> float:
    """GPS time of week of the *start* of this subframe, s (HOW TOW count × 6 − 6)."""
    return _u(sf, 300, 31, 17) * 6.0 - 6.0


def decode_lnav_subframe(sf: int) -> dict[str, Any]:
    """Decode the fields of one LNAV subframe (IS-GPS-200 §20.3.3).

    Args:
        sf: 300-bit subframe (see :func:`lnav_subframe_from_words30`).
    Returns:
        a dict with ``id`` (subframe 1..5), ``tow_s`` (start of the subframe, s of
        week) and, for subframes 1–3, the ephemeris/clock fields in SI units and
        radians; for subframe 4 page 18 (``page_svid`` 56) the Klobuchar and UTC
        parameters.  Other pages give only ``id``, ``tow_s`` and ``page_svid``.
    """
    n = 300
    sid = lnav_subframe_id(sf)
    out: dict[str, Any] = {"id": sid, "tow_s": lnav_tow_s(sf)}
    pi = GPS_PI
    if sid == 1:
        out.update(
            week10=_u(sf, n, 61, 10),
            l2_codes=_u(sf, n, 71, 2),
            l2p_flag=_u(sf, n, 91, 1),
            ura_index=_u(sf, n, 73, 4),
            health=_u(sf, n, 77, 6),
            iodc=(_u(sf, n, 83, 2) << 8) | _u(sf, n, 211, 8),
            tgd_s=_s(sf, n, 197, 8) * 2.0**-31,
            toc_sow=_u(sf, n, 219, 16) * 16.0,
            af2_sps2=_s(sf, n, 241, 8) * 2.0**-55,
            af1_sps=_s(sf, n, 249, 16) * 2.0**-43,
            af0_s=_s(sf, n, 271, 22) * 2.0**-31,
        )
    elif sid == 2:
        out.update(
            iode=_u(sf, n, 61, 8),
            crs_m=_s(sf, n, 69, 16) * 2.0**-5,
            delta_n_rps=_s(sf, n, 91, 16) * 2.0**-43 * pi,
            m0_rad=_s2(sf, n, 107, 8, 121, 24) * 2.0**-31 * pi,
            cuc_rad=_s(sf, n, 151, 16) * 2.0**-29,
            ecc=_u2(sf, n, 167, 8, 181, 24) * 2.0**-33,
            cus_rad=_s(sf, n, 211, 16) * 2.0**-29,
            sqrt_a_sqrtm=_u2(sf, n, 227, 8, 241, 24) * 2.0**-19,
            toe_sow=_u(sf, n, 271, 16) * 16.0,
            fit_flag=_u(sf, n, 287, 1),
        )
    elif sid == 3:
        out.update(
            cic_rad=_s(sf, n, 61, 16) * 2.0**-29,
            omega0_rad=_s2(sf, n, 77, 8, 91, 24) * 2.0**-31 * pi,
            cis_rad=_s(sf, n, 121, 16) * 2.0**-29,
            i0_rad=_s2(sf, n, 137, 8, 151, 24) * 2.0**-31 * pi,
            crc_m=_s(sf, n, 181, 16) * 2.0**-5,
            omega_rad=_s2(sf, n, 197, 8, 211, 24) * 2.0**-31 * pi,
            omega_dot_rps=_s(sf, n, 241, 24) * 2.0**-43 * pi,
            iode=_u(sf, n, 271, 8),
            idot_rps=_s(sf, n, 279, 14) * 2.0**-43 * pi,
        )
    elif sid in (4, 5):
        out["page_svid"] = _u(sf, n, 63, 6)
        if sid == 4 and out["page_svid"] == 56:
            out.update(
                alpha=(_s(sf, n, 69, 8) * 2.0**-30, _s(sf, n, 77, 8) * 2.0**-27,
                       _s(sf, n, 91, 8) * 2.0**-24, _s(sf, n, 99, 8) * 2.0**-24),
                beta=(_s(sf, n, 107, 8) * 2.0**11, _s(sf, n, 121, 8) * 2.0**14,
                      _s(sf, n, 129, 8) * 2.0**16, _s(sf, n, 137, 8) * 2.0**16),
                a1_sps=_s(sf, n, 151, 24) * 2.0**-50,
                a0_s=_s2(sf, n, 181, 24, 211, 8) * 2.0**-30,
                tot_s=_u(sf, n, 219, 8) * 4096.0,
                wnt=_u(sf, n, 227, 8),
                dt_ls_s=_s(sf, n, 241, 8),
                wn_lsf=_u(sf, n, 249, 8),
                dn=_u(sf, n, 257, 8),
                dt_lsf_s=_s(sf, n, 271, 8),
            )
    return out


# --- Galileo I/NAV ------------------------------------------------------------------


def _crc24q(bits: int, nbits: int) -> int:
    """CRC-24Q (polynomial 0x1864CFB) of the ``nbits`` most significant bits of ``bits``."""
    crc = 0
    for i in range(nbits - 1, -1, -1):
        b = (bits >> i) & 1
        top = (crc >> 23) & 1
        crc = ((crc << 1) & 0xFFFFFF) ^ (0x864CFB if top ^ b else 0)
    return crc


def inav_word_from_page(even120: int, odd120: int) -> int | None:
    """The 128-bit I/NAV data word of one nominal page, CRC checked.

    Args:
        even120, odd120: the even and odd page parts, 120 bits each (even/odd bit,
            page type, data, ..., tail), first transmitted bit most significant.
    Returns:
        the word (6-bit word type first) or None when the parts are not a nominal
        even/odd pair or the CRC-24Q (over the 196 bits it covers) fails.
    """
    if _u(even120, 120, 1, 1) != 0 or _u(odd120, 120, 1, 1) != 1:
        return None
    if _u(even120, 120, 2, 1) or _u(odd120, 120, 2, 1):  # alert pages
        return None
    covered = ((even120 >> 6) << 82) | _u(odd120, 120, 1, 82)  # even 1..114, odd 1..82
    if _crc24q(covered, 196) != _u(odd120, 120, 83, 24):
        return None
    return (_u(even120, 120, 3, 112) << 16) | _u(odd120, 120, 3, 16)


def _sisa_m(idx: int) -> float:
    """Galileo SISA index → metres (OS SIS ICD §5.1.12); 255 = no accuracy prediction."""
    if idx < 50:
        return idx * 0.01
    if idx < 75:
        return 0.5 + (idx - 50) * 0.02
    if idx < 100:
        return 1.0 + (idx - 75) * 0.04
    if idx < 126:
        return 2.0 + (idx - 100) * 0.16
    return float("nan")


def decode_inav_word(word: int) -> dict[str, Any]:
    """Decode I/NAV word types 1–5 (other types: only ``type``).

    Args:
        word: 128-bit data word (see :func:`inav_word_from_page`).
    Returns:
        dict with ``type`` and the fields of that word in SI units and radians.
    """
    n = 128
    wt = _u(word, n, 1, 6)
    out: dict[str, Any] = {"type": wt}
    pi = GPS_PI
    if wt == 1:
        out.update(iod=_u(word, n, 7, 10), toe_sow=_u(word, n, 17, 14) * 60.0,
                   m0_rad=_s(word, n, 31, 32) * 2.0**-31 * pi,
                   ecc=_u(word, n, 63, 32) * 2.0**-33,
                   sqrt_a_sqrtm=_u(word, n, 95, 32) * 2.0**-19)
    elif wt == 2:
        out.update(iod=_u(word, n, 7, 10), omega0_rad=_s(word, n, 17, 32) * 2.0**-31 * pi,
                   i0_rad=_s(word, n, 49, 32) * 2.0**-31 * pi,
                   omega_rad=_s(word, n, 81, 32) * 2.0**-31 * pi,
                   idot_rps=_s(word, n, 113, 14) * 2.0**-43 * pi)
    elif wt == 3:
        out.update(iod=_u(word, n, 7, 10), omega_dot_rps=_s(word, n, 17, 24) * 2.0**-43 * pi,
                   delta_n_rps=_s(word, n, 41, 16) * 2.0**-43 * pi,
                   cuc_rad=_s(word, n, 57, 16) * 2.0**-29, cus_rad=_s(word, n, 73, 16) * 2.0**-29,
                   crc_m=_s(word, n, 89, 16) * 2.0**-5, crs_m=_s(word, n, 105, 16) * 2.0**-5,
                   sisa_m=_sisa_m(_u(word, n, 121, 8)))
    elif wt == 4:
        out.update(iod=_u(word, n, 7, 10), svid=_u(word, n, 17, 6),
                   cic_rad=_s(word, n, 23, 16) * 2.0**-29, cis_rad=_s(word, n, 39, 16) * 2.0**-29,
                   toc_sow=_u(word, n, 55, 14) * 60.0, af0_s=_s(word, n, 69, 31) * 2.0**-34,
                   af1_sps=_s(word, n, 100, 21) * 2.0**-46,
                   af2_sps2=_s(word, n, 121, 6) * 2.0**-59)
    elif wt == 5:
        # ai0 7-17, ai1 18-28, ai2 29-42, region flags 43-47, BGD 48-57 and 58-67,
        # E5b HS 68-69, E1-B HS 70-71, E5b DVS 72, E1-B DVS 73, WN 74-85, TOW 86-105
        e5b_hs, e1b_hs = _u(word, n, 68, 2), _u(word, n, 70, 2)
        e5b_dvs, e1b_dvs = _u(word, n, 72, 1), _u(word, n, 73, 1)
        out.update(ai=(_u(word, n, 7, 11) * 2.0**-2, _s(word, n, 18, 11) * 2.0**-8,
                       _s(word, n, 29, 14) * 2.0**-15),
                   bgd_e1e5a_s=_s(word, n, 48, 10) * 2.0**-32,
                   bgd_e1e5b_s=_s(word, n, 58, 10) * 2.0**-32,
                   # RINEX 3 health bits: E1-B DVS 0, E1-B HS 1-2, E5b DVS 6, E5b HS 7-8
                   health=e1b_dvs | (e1b_hs << 1) | (e5b_dvs << 6) | (e5b_hs << 7),
                   wn=_u(word, n, 74, 12), tow_s=float(_u(word, n, 86, 20)))
    return out


# --- assembly into EPHEMERIS rows ---------------------------------------------------------


@dataclass
class NavDecoder:
    """Collects decoded subframes/words per satellite and emits ephemeris rows.

    Feed it with :meth:`add_lnav` (GPS, QZSS) and :meth:`add_inav` (Galileo) in
    reception order; read :meth:`ephemeris` and :attr:`iono` at the end.  A row is
    emitted when subframes 1–3 (LNAV) or words 1–5 (I/NAV) with one issue of data
    are present; a repeated broadcast of the same set is emitted once.

    Attributes:
        iono: broadcast ionosphere parameters (``gps_alpha``, ``gps_beta``, ``gal_ai``).
        utc: GPS–UTC parameters of the last subframe 4 page 18.
        counts: decoded units by kind, for the reader's metadata.
    """

    iono: dict[str, tuple[float, ...]] = field(default_factory=dict)
    utc: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    _parts: dict[tuple[str, int], dict[str, Any]] = field(default_factory=dict)
    _rows: list[dict[str, Any]] = field(default_factory=list)
    _seen: set[tuple[Any, ...]] = field(default_factory=set)

    def _count(self, key: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1

    def add_lnav(self, sat: str, sf: int, t_rx_gps_s: float) -> None:
        """Add one 300-bit LNAV subframe of satellite ``sat`` (``G..`` or ``J..``) received
        near GPS time ``t_rx_gps_s`` (to within a few days)."""
        d = decode_lnav_subframe(sf)
        sid = d["id"]
        self._count(f"lnav_sf{sid}")
        t_tx = nearest_time(d["tow_s"], t_rx_gps_s)
        d["t_tx_s"] = t_tx
        if sid == 4 and "alpha" in d:
            self.iono["gps_alpha"] = d["alpha"]
            self.iono["gps_beta"] = d["beta"]
            self.utc = {k: float(d[k]) for k in ("a0_s", "a1_sps", "tot_s", "wnt", "dt_ls_s",
                                                 "wn_lsf", "dn", "dt_lsf_s")}
            return
        if sid not in (1, 2, 3):
            return
        self._parts[(sat, sid)] = d
        sf1, sf2, sf3 = (self._parts.get((sat, k)) for k in (1, 2, 3))
        if sf1 is None or sf2 is None or sf3 is None:
            return
        if not (sf2["iode"] == sf3["iode"] == (sf1["iodc"] & 0xFF)):
            return
        key = (sat, sf1["iodc"], sf2["iode"], sf2["toe_sow"], sf1["toc_sow"])
        if key in self._seen:
            return
        self._seen.add(key)
        t_ref = sf1["t_tx_s"]
        t_toe = nearest_time(sf2["toe_sow"], t_ref)
        self._rows.append(dict(
            sat=sat, t_toc_s=nearest_time(sf1["toc_sow"], t_ref), t_toe_s=t_toe, t_tx_s=t_ref,
            af0_s=sf1["af0_s"], af1_sps=sf1["af1_sps"], af2_sps2=sf1["af2_sps2"],
            iode=sf2["iode"], iodc=sf1["iodc"],
            crs_m=sf2["crs_m"], crc_m=sf3["crc_m"], cus_rad=sf2["cus_rad"], cuc_rad=sf2["cuc_rad"],
            cis_rad=sf3["cis_rad"], cic_rad=sf3["cic_rad"], delta_n_rps=sf2["delta_n_rps"],
            m0_rad=sf2["m0_rad"], ecc=sf2["ecc"], sqrt_a_sqrtm=sf2["sqrt_a_sqrtm"],
            omega0_rad=sf3["omega0_rad"], i0_rad=sf3["i0_rad"], omega_rad=sf3["omega_rad"],
            omega_dot_rps=sf3["omega_dot_rps"], idot_rps=sf3["idot_rps"],
            week=int(np.floor(t_toe / SECONDS_PER_WEEK)), toe_sow=sf2["toe_sow"],
            accuracy_m=_URA_M[sf1["ura_index"]], health=sf1["health"], tgd_s=sf1["tgd_s"],
            tgd2_s=np.nan,
            # fit flag 0: 4 h; 1: more than 4 h (IS-GPS-200 Table 20-XII; 6 h is the shortest)
            fit_h=4.0 if sf2["fit_flag"] == 0 else 6.0, data_source=0,
            l2_codes=float(sf1["l2_codes"]), l2p_flag=float(sf1["l2p_flag"]),
        ))

    def add_inav(self, sat: str, word: int, t_rx_gps_s: float, data_source: int = 1) -> None:
        """Add one 128-bit I/NAV data word of Galileo satellite ``sat`` received near
        ``t_rx_gps_s``; ``data_source`` is the EPHEMERIS bit for the signal (1 = I/NAV)."""
        d = decode_inav_word(word)
        wt = d["type"]
        self._count(f"inav_w{wt}")
        if wt == 5:
            self.iono["gal_ai"] = d["ai"]
        if wt not in (1, 2, 3, 4, 5):
            return
        self._parts[(sat, 100 + wt)] = d
        got = [self._parts.get((sat, 100 + k)) for k in (1, 2, 3, 4, 5)]
        w = [x for x in got if x is not None]
        if len(w) != 5:
            return
        w1, w2, w3, w4, w5 = w
        if not (w1["iod"] == w2["iod"] == w3["iod"] == w4["iod"]):
            return
        key = (sat, w1["iod"], w1["toe_sow"], w4["toc_sow"], w5["health"])
        if key in self._seen:
            return
        self._seen.add(key)
        t_toe = nearest_time(w1["toe_sow"], t_rx_gps_s)
        self._rows.append(dict(
            sat=sat, t_toc_s=nearest_time(w4["toc_sow"], t_rx_gps_s), t_toe_s=t_toe,
            t_tx_s=np.nan, af0_s=w4["af0_s"], af1_sps=w4["af1_sps"], af2_sps2=w4["af2_sps2"],
            iode=w1["iod"], iodc=w1["iod"],
            crs_m=w3["crs_m"], crc_m=w3["crc_m"], cus_rad=w3["cus_rad"], cuc_rad=w3["cuc_rad"],
            cis_rad=w4["cis_rad"], cic_rad=w4["cic_rad"], delta_n_rps=w3["delta_n_rps"],
            m0_rad=w1["m0_rad"], ecc=w1["ecc"], sqrt_a_sqrtm=w1["sqrt_a_sqrtm"],
            omega0_rad=w2["omega0_rad"], i0_rad=w2["i0_rad"], omega_rad=w2["omega_rad"],
            omega_dot_rps=w3["omega_dot_rps"], idot_rps=w2["idot_rps"],
            week=int(np.floor(t_toe / SECONDS_PER_WEEK)), toe_sow=w1["toe_sow"],
            accuracy_m=w3["sisa_m"], health=w5["health"], tgd_s=w5["bgd_e1e5a_s"],
            tgd2_s=w5["bgd_e1e5b_s"], fit_h=np.nan, data_source=data_source,
            l2_codes=np.nan, l2p_flag=np.nan,
        ))

    def ephemeris(self) -> pd.DataFrame:
        """The emitted rows as an :data:`~mavpost.log.EPHEMERIS` table, sorted by sat and toc."""
        if not self._rows:
            return EPHEMERIS.empty()
        cols = {c: [r[c] for r in self._rows] for c in EPHEMERIS.names}
        df = EPHEMERIS.make(cols)
        return df.sort_values(["sat", "t_toc_s"], kind="stable").reset_index(drop=True)
