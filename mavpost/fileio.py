"""Small file and value helpers shared by every room that writes output (no format knowledge).

* :func:`atomic_output` — write to a temporary name beside the target, rename on success,
  so a reader never sees a half-written file.
* :func:`check_output_file`, :func:`check_output_dir` — check an output location before
  any work starts, with the one rule every command that writes follows: the folder that
  holds what you name must already exist and be writable; mavpost creates the output
  folder you name (``demo -o``, ``simulate flight``) but never the folders above it, so a
  typo cannot scatter folders over the file system.
* :func:`jsonable` — turn configuration and metadata values (numpy scalars and arrays,
  tuples, paths, dataclasses) into plain JSON values; non-finite floats become ``null``
  so the text is strict JSON (what Foxglove and other tools parse).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from mavpost.errors import ConfigError, SchemaError


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched.

    Raises:
        ConfigError: ``path`` names a folder (see :func:`check_output_file` to check
            a location before the work).
    """
    target = Path(path)
    if target.name in ("", ".", "..") or target.is_dir():
        raise ConfigError(f"{path}: names a folder, not a file; give a file name")
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


def _probe_writable(folder: Path, target: Path, what: str) -> None:
    """Create and remove a temporary file in ``folder`` (what the atomic writer will do)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".mavpost-probe-", dir=folder)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ConfigError(f"{what} {target}: cannot write in the folder {folder} ({reason}); "
                          "choose a folder you can write to") from err
    os.close(fd)
    os.unlink(name)


def _no_folders_above(folder: Path, target: Path, what: str) -> None:
    if not folder.exists():
        raise ConfigError(f"{what} {target}: the folder {folder} does not exist; create it "
                          "first (mavpost creates no folders above its outputs)")
    if not folder.is_dir():
        raise ConfigError(f"{what} {target}: {folder} is not a folder")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and a.samefile(b)
    except OSError:
        return False


def check_output_file(path: str | Path, *, what: str = "output file",
                      inputs: Sequence[str | Path] = ()) -> Path:
    """Check, before any work, that a file can be written at ``path``.

    The file's folder must exist and be writable (probed with a temporary file); the
    path must not name a folder, a special file or one of ``inputs``.  An existing
    regular file is fine (it is replaced, atomically, when the result is written).

    Args:
        path: the output file as the user gave it.
        what: how messages call it (e.g. ``"-o"``).
        inputs: files the command reads, which must not be overwritten.
    Returns:
        ``path`` as a Path.
    Raises:
        ConfigError: one line saying what is wrong and what to do.
    """
    raw = str(path)
    target = Path(path)
    if raw == "" or raw.endswith(("/", os.sep)) or target.name in ("", ".", "..") \
            or target.is_dir():
        raise ConfigError(f"{what} {raw or repr(raw)}: names a folder, not a file; give a "
                          f"file name, e.g. {target / 'result.csv'}")
    _no_folders_above(target.parent, target, what)
    if target.exists() and not target.is_file():
        raise ConfigError(f"{what} {target}: exists and is not a regular file; "
                          "give the name of a file to write")
    for src in inputs:
        if _same_file(target, Path(src)):
            raise ConfigError(f"{what} {target}: is one of the input files; "
                              "write the result to another file")
    _probe_writable(target.parent, target, what)
    return target


def check_output_dir(path: str | Path, *, what: str = "output folder") -> Path:
    """Check, before any work, that results can be written into the folder ``path``.

    An existing folder must be writable; a missing one is created later by the writer,
    so its parent must exist and be writable (mavpost never creates the folders above).

    Returns:
        ``path`` as a Path.
    Raises:
        ConfigError: one line saying what is wrong and what to do.
    """
    target = Path(path)
    if target.exists():
        if not target.is_dir():
            raise ConfigError(f"{what} {target}: exists and is not a folder; "
                              "give a folder (it is created if it does not exist)")
        _probe_writable(target, target, what)
        return target
    parent = target.absolute().parent
    _no_folders_above(parent, target, what)
    _probe_writable(parent, target, what)
    return target


def jsonable(value: Any, where: str = "value", *,
             default: Callable[[Any], Any] | None = None) -> Any:
    """A plain-JSON copy of ``value``: dicts (string keys), lists, str, int, float, bool, None.

    Tuples and arrays become lists, numpy scalars Python scalars, NaN/±inf ``None``,
    paths strings, dataclasses dicts.  Anything else becomes ``default(value)`` when
    ``default`` is given (e.g. ``str``, as for ``json.dumps``) and otherwise raises
    :class:`SchemaError` naming ``where``.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, np.ndarray):
        return [jsonable(v, where, default=default) for v in value.tolist()]
    if isinstance(value, list | tuple):
        return [jsonable(v, f"{where}[{i}]", default=default) for i, v in enumerate(value)]
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, f"{where}[{k!r}]", default=default)
                for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value), where, default=default)
    if default is not None:
        return default(value)
    raise SchemaError(
        f"{where}: a {type(value).__name__} cannot be stored as JSON; "
        "use numbers, strings, lists or dicts"
    )
