"""MCAP JSON messages: the reader's one-pass decoding gives what per-message json.loads
gives, the compiled writer what per-row json.dumps gives."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from mavpost.formats import mcap as mc
from mavpost.formats.mcap import _json_messages

CASES = [
    [b'{"t_gps_s":1398778440.01,"lat_rad":0.91,"x":null}', b'{"rows":[{"sat":"G05"}]}'],
    [b'{"a":1}', b' {"b":2}'],  # whitespace around a value: the plain way
    [b'{"a":1} ', b"{}"],
    [b'{"a":"\xc3\xa9"}', b"{}"],  # not ASCII
    [b"1", b"2", b"[]"],
    [],
]
BAD = [[b"[1", b"2]"], [b"1,2", b"3"], [b'{"a":"}', b'{"}'], [b"{}", b""], [b"{} {}"]]


@pytest.mark.parametrize("data", CASES)
def test_same_values_as_json_loads(data: list[bytes]) -> None:
    assert _json_messages(data) == [json.loads(d) for d in data]


@pytest.mark.parametrize("data", BAD)
def test_a_message_that_is_not_one_json_value_is_an_error(data: list[bytes]) -> None:
    with pytest.raises(ValueError):
        _json_messages(data)


def _old_row_payloads(df: pd.DataFrame) -> list[bytes]:
    """The per-row json.dumps the compiled writer replaced (its reference)."""
    lists = []
    for c in df.columns:
        arr = df[c].to_numpy()
        vals = arr.astype(np.float64).tolist() if arr.dtype.kind == "f" else arr.tolist()
        lists.append([None if isinstance(v, float) and not math.isfinite(v) else v
                      for v in vals])
    return [json.dumps(dict(zip(map(str, df.columns), row, strict=True)),
                       separators=(",", ":"), allow_nan=False, ensure_ascii=False).encode()
            for row in zip(*lists, strict=True)]


def _table() -> pd.DataFrame:
    rng = np.random.default_rng(5)
    n = 9000  # more than one chunk of rows
    x = rng.normal(size=n) * 10.0 ** rng.integers(-12, 12, size=n)
    x[::13] = np.nan
    x[5::17] = np.inf
    x[7::19] = -np.inf
    return pd.DataFrame({"t_gps_s": 1398778440.0 + 0.01 * np.arange(n), "x": x,
                         "f32": rng.normal(size=n).astype(np.float32),
                         "i8": rng.integers(-100, 100, n).astype(np.int8),
                         "u64": rng.integers(0, 2**63, n).astype(np.uint64),
                         "ok": rng.random(n) < 0.5, 'q"uote\\d': rng.normal(size=n)})


def test_solution_rows_are_the_json_of_each_row() -> None:
    df = _table()
    assert mc._row_payloads(df) == _old_row_payloads(df)
    text = df.assign(s=["a"] * len(df))  # a text column: the plain way, same result
    assert mc._row_payloads(text) == _old_row_payloads(text)


def test_location_fix_rows() -> None:
    df = _table()
    sol = pd.DataFrame({"lat_rad": df["x"] * 1e-9, "lon_rad": df["t_gps_s"] * 1e-10,
                        "h_m": df["x"], "pn_sigma_m": np.abs(df["x"]),
                        "pe_sigma_m": 2.0, "pd_sigma_m": 3.0})
    ns = mc.ns_from_gps(df["t_gps_s"])
    got = mc._fix_payloads(sol, ns, "lat_rad", "lon_rad",
                           ("pn_sigma_m", "pe_sigma_m", "pd_sigma_m"))
    assert len(got) == len(df)
    for i in (0, 5, 13, 7, 4444, len(df) - 1):
        d = json.loads(got[i])
        assert d["timestamp"] == {"sec": int(ns[i] // 10**9), "nsec": int(ns[i] % 10**9)}
        assert d["frame_id"] == mc.FIX_FRAME_ID
        lat = np.degrees(sol["lat_rad"].iloc[i])
        assert d["latitude"] == (float(lat) if np.isfinite(lat) else None)
        sn = sol["pn_sigma_m"].iloc[i]
        if np.isfinite(sn):
            assert d["position_covariance"][4] == sn**2
            assert d["position_covariance"][0] == 4.0 and d["position_covariance_type"] == 2
        else:
            assert d["position_covariance"] == [0.0] * 9
            assert d["position_covariance_type"] == 0
    assert got[0] == json.dumps(json.loads(got[0]), separators=(",", ":")).encode()
