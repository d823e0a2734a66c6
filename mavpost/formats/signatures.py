"""What a file is, from its first bytes, when no reader claims it.

An unknown-format error that only dumps bytes (``b'ULog\\x01…'``) leaves the user to
guess; :func:`recognise` names the formats whose signature is plain to see, so the
registry can say "a PX4 ULog file that ..." or "a Septentrio SBF file: mavpost does not
read it yet".  Signatures come from the formats' own specifications (magic bytes and
header lines); nothing here reads further than the head the sniffers see.
"""

from __future__ import annotations

import re

_SIGNATURES: tuple[tuple[str, bytes, bool], ...] = (
    # (description, prefix, mavpost reads it)
    ("a PX4 ULog file", b"ULog\x01\x12\x35", True),
    ("a ROS 1 bag", b"#ROSBAG V2.0", True),
    ("a ROS 1 bag (format 1.2)", b"#ROSRECORD V1.2", True),
    ("an ArduPilot DataFlash log", b"\xa3\x95\x80\x80", True),
    ("an SQLite database (a ROS 2 bag is one, with its metadata.yaml beside it)",
     b"SQLite format 3\x00", True),
    ("an RTKLIB time-tag file (it is read together with the file it tags: give that file)",
     b"TIMETAG RTKLIB", True),
    ("a LAS/LAZ point cloud", b"LASF", False),
    ("a NovAtel binary log (log the ASCII form, e.g. INSPVAXA, BESTPOSA)", b"\xaa\x44\x12", False),
    ("a NovAtel short binary log (log the ASCII form)", b"\xaa\x44\x13", False),
    ("a Septentrio SBF file", b"$@", False),
    ("an HDF5 file", b"\x89HDF\r\n\x1a\n", False),
    ("a PNG image", b"\x89PNG\r\n", False),
    ("a PDF document", b"%PDF-", False),
)
_NMEA = re.compile(rb"^\$(GP|GN|GL|GA|GB|BD|GQ)[A-Z]{3},")
_NOVATEL_ASCII = re.compile(rb"^[#%][A-Z0-9]+A?,")


def recognise(head: bytes) -> tuple[str, bool] | None:
    """``(description, mavpost has a reader for it)`` of a file whose first bytes are
    ``head`` (decompressed), or None when nothing is recognised."""
    for desc, prefix, readable in _SIGNATURES:
        if head.startswith(prefix):
            return desc, readable
    if _NMEA.match(head):
        return "NMEA 0183 text", False
    if _NOVATEL_ASCII.match(head) and b";" in head[:400]:
        return "a NovAtel ASCII log", True
    return None


def unknown_message(head: bytes, known: str) -> str:
    """The text of the error for an unclaimed file: the recognised format when there is
    one, else the formats mavpost reads (``known``) and the first bytes."""
    found = recognise(head)
    if found is None:
        return f"unknown format: not {known}; first bytes {head[:24]!r}"
    desc, readable = found
    if not readable:
        return f"{desc}: mavpost does not read it yet"
    return (f"{desc}, but its reader does not accept it (damaged at the start, or a "
            f"variant mavpost does not know); first bytes {head[:24]!r}")
