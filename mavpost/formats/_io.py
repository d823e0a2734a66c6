"""Reading (possibly compressed) files as bytes, recognised by their content.

* :func:`open_bytes` — the whole file, decompressed: gzip (``.gz``), Unix compress
  (``.Z``), bzip2, a single-member zip, and Hatanaka compact RINEX (``.crx``,
  ``.yyd``; CRINEX 1 and 3) on top of any of them.  The kind is told by magic bytes
  and the CRINEX header line, never by the file name.
* :func:`read_head` — the first bytes after the general decompression (no Hatanaka
  step), cheap even for large files: what format sniffers look at.

Compact RINEX is expanded with the ``hatanaka`` package (the C ``crx2rnx`` of
Y. Hatanaka, bundled).  Every failure becomes a :class:`~mavpost.errors.FormatError`.
"""

from __future__ import annotations

import bz2
import gzip
import io
import re
import zipfile
import zlib
from pathlib import Path

from mavpost.errors import FormatError

_GZIP = b"\x1f\x8b"
_LZW = b"\x1f\x9d"
_BZ2 = b"BZh"
_ZIP = b"PK\x03\x04"
_CRINEX_LABEL = b"CRINEX VERS   / TYPE"


def compression_of(head: bytes) -> str:
    """``"gzip"``, ``"compress"``, ``"bzip2"``, ``"zip"`` or ``""`` from the first bytes."""
    if head.startswith(_GZIP):
        return "gzip"
    if head.startswith(_LZW):
        return "compress"
    if head.startswith(_BZ2):
        return "bzip2"
    if head.startswith(_ZIP):
        return "zip"
    return ""


def is_crinex(head: bytes) -> bool:
    """True if ``head`` (decompressed) starts with a Compact RINEX header line."""
    first = head[:100].split(b"\n", 1)[0]
    return _CRINEX_LABEL in first or b"COMPACT RINEX FORMAT" in first


_CUT_NOTES: dict[str, str] = {}


def take_cut_note(path: str | Path) -> str | None:
    """The warning left by the last decompression of ``path`` when its gzip stream was cut
    off (the text up to the cut was returned), or None; the note is removed."""
    return _CUT_NOTES.pop(str(Path(path)), None)


def _general_decompress(path: Path, raw: bytes) -> bytes:
    kind = compression_of(raw[:4])
    try:
        if kind == "gzip":
            # zlib with automatic header detection is a little faster than gzip.decompress
            # and handles concatenated members via the loop below.
            out = []
            data = raw
            while data:
                d = zlib.decompressobj(wbits=47)
                out.append(d.decompress(data))
                if not d.eof:
                    got = b"".join(out)
                    if not got:
                        raise EOFError("compressed stream ends early")
                    # cut off (a copy or download that stopped): keep what it held
                    _CUT_NOTES[str(path)] = (
                        f"{path}: the gzip stream ends early at compressed byte {len(raw)} "
                        f"(cut off); read up to what it holds ({len(got)} bytes of text)")
                    return got
                data = d.unused_data
                if data and not data.startswith(_GZIP):
                    break  # trailing garbage after the last member, as gzip tolerates
            return b"".join(out)
        if kind == "compress":
            import ncompress  # a dependency of hatanaka

            return bytes(ncompress.decompress(raw))
        if kind == "bzip2":
            return bz2.decompress(raw)
        if kind == "zip":
            with zipfile.ZipFile(io.BytesIO(raw)) as z:
                names = z.namelist()
                if len(names) != 1:
                    raise FormatError(path, "", f"the zip archive holds {len(names)} files; "
                                      "unpack it and read the file you mean")
                return z.read(names[0])
    except FormatError:
        raise
    except (OSError, EOFError, zlib.error, ValueError, zipfile.BadZipFile) as err:
        where = f"byte {_bad_offset(raw)}" if kind == "gzip" else f"{kind} stream"
        raise FormatError(path, where, f"the {kind} stream is corrupt or truncated ({err}); "
                          "re-download the file") from err
    return raw


def _bad_offset(raw: bytes, block: int = 4096) -> int:
    """The compressed byte (to a block) where a gzip stream breaks, or its length when it
    ends early."""
    d = zlib.decompressobj(wbits=47)
    for pos in range(0, len(raw), block):
        try:
            d.decompress(raw[pos:pos + block])
        except zlib.error:
            return pos
        if d.eof:  # the first member is whole: the trouble is in a later one
            break
    return len(raw)


def _crx_to_rinex(path: Path, crx: bytes) -> bytes:
    from hatanaka import HatanakaException, crx2rnx

    try:
        out = crx2rnx(crx)
    except HatanakaException as err:
        msg = str(err).strip().replace("\n", " ")
        m = re.search(r"line\s+(\d+)", msg, flags=re.IGNORECASE)
        where = f"line {m.group(1)}" if m else ""
        raise FormatError(path, where, f"bad Compact RINEX (Hatanaka) data: {msg}; "
                          "re-download the file or expand it with crx2rnx to see more") from err
    return out if isinstance(out, bytes) else out.encode()


def _cut_crx_to_rinex(path: Path, crx: bytes) -> bytes:
    """The RINEX text of a cut Compact RINEX stream, as far as it goes: the bundled
    ``crx2rnx`` stops at the cut with an error but has written the epochs before it (the
    ``hatanaka`` wrapper drops them, so the program is run directly here)."""
    import subprocess

    import hatanaka

    exe = Path(hatanaka.__file__).parent / "bin" / "crx2rnx"
    try:
        proc = subprocess.run([str(exe), "-"], input=crx[:crx.rfind(b"\n") + 1],
                              capture_output=True, check=False, timeout=600)
    except (OSError, subprocess.SubprocessError):
        return _crx_to_rinex(path, crx)  # the library's own error
    if proc.returncode and not proc.stdout:
        return _crx_to_rinex(path, crx)
    return proc.stdout


def open_bytes(path: str | Path) -> bytes:
    """The file's content, decompressed (gzip/compress/bzip2/zip, then Hatanaka CRX).

    Raises:
        FormatError: the file cannot be read or a compressed stream is corrupt.
    """
    return decompress_file(path)[0]


def decompress_file(path: str | Path) -> tuple[bytes, tuple[str, ...]]:
    """The file's content, decompressed, and the layers removed (e.g. ``("gzip", "crx")``)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise FormatError(p, "", f"cannot read the file ({err.strerror})") from err
    layers: list[str] = []
    kind = compression_of(raw[:4])
    data = _general_decompress(p, raw)
    if kind:
        layers.append(kind)
    if is_crinex(data[:200]):
        data = (_cut_crx_to_rinex(p, data) if str(p) in _CUT_NOTES
                else _crx_to_rinex(p, data))
        layers.append("crx")
    return data, tuple(layers)


def read_head(path: str | Path, size: int = 4096) -> bytes:
    """The first ``size`` bytes of the file after gzip/compress/bzip2/zip decompression.

    Compact RINEX is *not* expanded (its header already holds the RINEX header).
    Returns fewer bytes for short files; a corrupt stream gives what could be read.
    """
    p = Path(path)
    try:
        with p.open("rb") as f:
            start = f.read(4)
            kind = compression_of(start)
            f.seek(0)
            if kind == "gzip":
                return _gzip_head(f, size)
            if kind == "bzip2":
                with bz2.BZ2File(f) as b:
                    return _read_upto(b, size)
            if kind:
                return _general_decompress(p, f.read())[:size]
            return f.read(size)
    except OSError as err:
        raise FormatError(p, "", f"cannot read the file ({err})") from err


def _gzip_head(f: io.BufferedIOBase | io.BufferedReader, size: int) -> bytes:
    """Up to ``size`` decompressed bytes of a gzip file, also when its stream is cut or
    damaged further on (what could be decompressed before; GzipFile drops it)."""
    out = bytearray()
    d = zlib.decompressobj(wbits=47)
    while len(out) < size:
        chunk = f.read(1 << 16)
        if not chunk:
            break
        while chunk and len(out) < size:
            try:
                out += d.decompress(chunk)
            except zlib.error:
                return bytes(out[:size])
            chunk = b""
            if d.eof:  # the next member, if any
                rest = d.unused_data
                if not rest.startswith(_GZIP):
                    return bytes(out[:size])
                d = zlib.decompressobj(wbits=47)
                chunk = rest
    return bytes(out[:size])


def _read_upto(stream: io.BufferedIOBase | gzip.GzipFile | bz2.BZ2File, size: int) -> bytes:
    parts: list[bytes] = []
    n = 0
    try:
        while n < size:
            chunk = stream.read(size - n)
            if not chunk:
                break
            parts.append(chunk)
            n += len(chunk)
    except (EOFError, OSError, zlib.error):
        pass
    return b"".join(parts)


def read_until(path: str | Path, marker: bytes, limit: int = 16 << 20) -> bytes:
    """The decompressed start of the file up to and including the line holding ``marker``.

    Used to read a header without expanding the whole file.  Returns everything read
    (at most ``limit`` bytes) when the marker is not found.
    """
    size = 16384
    while True:
        head = read_head(path, size)
        i = head.find(marker)
        if i >= 0:
            j = head.find(b"\n", i)
            return head[: j + 1] if j >= 0 else head
        if len(head) < size or size >= limit:
            return head
        size *= 4
