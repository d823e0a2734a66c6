"""The MCAP reader's fast record walk gives what the mcap library's record stream gives,
and steps aside (to the library, which reports the damage) on anything irregular."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.formats import mcap as mcap_mod
from mavpost.formats.mcap import write_mcap
from tests.unit.formats.sample_logs import full_log


@pytest.mark.parametrize("compression", ["zstd", "lz4", None])
def test_fast_walk_equals_the_library_stream(tmp_path: Path, compression: str | None,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    log, sols = full_log(np.random.default_rng(3))
    path = write_mcap(tmp_path / "f.mcap", log, sols, compression=compression)
    with open(path, "rb") as f:
        fast = mcap_mod._scan_fast(f)
    assert fast is not None
    with monkeypatch.context() as mp, open(path, "rb") as f:
        mp.setattr(mcap_mod, "_scan_fast", lambda f, drop=frozenset(): None)
        meta, chans, cut = mcap_mod._scan_records(path, f)
    assert cut is None and fast[0] == meta
    got = {c.topic: c for c in fast[1].values()}
    assert sorted(got) == sorted(chans)
    for k, c in chans.items():
        g = got[k]
        assert (g.schema_name, g.metadata, g.seq, g.ns, g.data) == \
            (c.schema_name, c.metadata, c.seq, c.ns, c.data), k


def test_fast_walk_refuses_cut_and_damaged_files(tmp_path: Path) -> None:
    log, sols = full_log(np.random.default_rng(3))
    data = write_mcap(tmp_path / "f.mcap", log, sols).read_bytes()
    for bad in (data[: len(data) // 2],
                data[:200] + bytes(b ^ 0x5A for b in data[200:300]) + data[300:]):
        p = tmp_path / "bad.mcap"
        p.write_bytes(bad)
        with open(p, "rb") as f:
            assert mcap_mod._scan_fast(f) is None
