"""CSV text of tables: shortest exact floats, the pandas layout, atomic writes."""

from __future__ import annotations

import io
import math
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.formats import csvtext
from mavpost.formats.csvtext import format_floats, write_csv, write_csv_to


def _bits(v: float) -> int:
    return int(struct.unpack("<q", struct.pack("<d", v))[0])


def _values() -> np.ndarray:
    """Floats of every kind a navigation table holds, and the awkward ones."""
    rng = np.random.default_rng(7)
    noisy = rng.normal(size=20000) * 10.0 ** rng.integers(-30, 30, size=20000)
    short = np.array([round(float(v), int(d)) for v, d in
                      zip(rng.normal(size=5000) * 1e3, rng.integers(0, 12, size=5000),
                          strict=True)])
    pow2 = 2.0 ** rng.integers(-300, 300, size=2000).astype(float)
    cents = rng.integers(-10**12, 10**12, size=3000) / 100.0
    f32 = rng.normal(size=2000).astype(np.float32).astype(np.float64)
    neighbours = np.nextafter(np.array([0.1, 0.3, 1e16, 1e-4, 1e23, 9.5, 2.0 ** 53]),
                              np.inf)
    special = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 2.2250738585072014e-308,
                        1.7976931348623157e308, 1e-250, 1e250, 9.999999999999999e22,
                        1e16, 9999999999999998.0, 1e-5, 1e-4, 9.9999e-5, 0.1, 1398778440.01,
                        480840.00999999046, 123456789012345678.0, 2.0 ** 53 + 2])
    x = np.concatenate([noisy, short, pow2, cents, f32, neighbours, special])
    return np.concatenate([x, -x])


def test_floats_are_pythons_repr_and_read_back_bit_exact() -> None:
    x = _values()
    text = format_floats(x)
    assert text == [repr(v) for v in x.tolist()]  # shortest, nearest, repr's layout
    back = [float(t) for t in text]
    assert [_bits(v) for v in back if not math.isnan(v)] == \
        [_bits(v) for v in x.tolist() if not math.isnan(v)]


def _mixed() -> pd.DataFrame:
    rng = np.random.default_rng(1)
    n = 20000  # more than one chunk of rows
    sat = np.array(["G01", "G02", 'E"3', "a,b", "line\nbreak", ""], dtype=object)
    text = sat[rng.integers(0, len(sat), n)]
    text[::7] = None
    return pd.DataFrame({
        "t_gps_s": 1398778440.0 + np.arange(n) * 0.01,
        "x": rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, size=n),
        "f32": rng.normal(size=n).astype(np.float32),
        "i8": rng.integers(-128, 127, size=n).astype(np.int8),
        "i64": rng.integers(-2**63, 2**63 - 1, size=n, dtype=np.int64),
        "u8": rng.integers(0, 255, size=n).astype(np.uint8),
        "flag": rng.random(n) < 0.5,
        "sat": text,
        "s": pd.array(text, dtype="string"),
        "with,comma": np.where(rng.random(n) < 0.1, np.nan, 1.5),
    })


def test_table_text_is_what_pandas_writes() -> None:
    df = _mixed()
    df["f32"] = df["f32"].astype(np.float64)  # pandas writes float32's own shortest repr
    f = io.BytesIO()
    write_csv_to(f, df)
    want = df.to_csv(index=False, na_rep="nan", lineterminator="\n")
    assert f.getvalue().decode("utf-8") == want


def test_table_reads_back_exactly(tmp_path: Path) -> None:
    df = _mixed()
    path = write_csv(tmp_path / "t.csv", df)
    back = pd.read_csv(path, keep_default_na=False, dtype={"sat": str, "s": str})
    for c in ("t_gps_s", "x", "with,comma"):
        a, b = df[c].to_numpy(), back[c].to_numpy(np.float64)
        assert np.array_equal(a, b, equal_nan=True), c
    assert np.array_equal(back["f32"].to_numpy(), df["f32"].to_numpy(np.float64))
    for c in ("i8", "i64", "u8", "flag"):
        assert np.array_equal(back[c].to_numpy(), df[c].to_numpy()), c
    want = [v if isinstance(v, str) else "nan" for v in df["sat"]]
    assert back["sat"].tolist() == want


def test_an_error_while_writing_leaves_no_file(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "t.csv"
    target.write_text("the old file\n")
    df = _mixed()
    calls = {"n": 0}
    real = csvtext._join_rows

    def stop_on_second_chunk(*args: object) -> int:
        calls["n"] += 1
        if calls["n"] == 2:  # part of the text is already in the temporary file
            raise KeyboardInterrupt
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(csvtext, "_join_rows", stop_on_second_chunk)
    with pytest.raises(KeyboardInterrupt):
        write_csv(target, df)
    assert calls["n"] == 2
    assert target.read_text() == "the old file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_empty_and_unequal_tables(tmp_path: Path) -> None:
    assert write_csv(tmp_path / "e.csv", pd.DataFrame({"a": [], "b": []})).read_text() \
        == "a,b\n"
    with pytest.raises(ValueError, match="equal lengths"):
        write_csv(tmp_path / "u.csv", {"a": np.zeros(3), "b": np.zeros(2)})
    assert not (tmp_path / "u.csv").exists()
