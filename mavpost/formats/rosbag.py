"""ROS 1 bags and ROS 2 bags (SQLite 3 or MCAP storage) → :class:`~mavpost.log.FlightLog`.

Message types read (the topic of each kind is the one of that type with the most
messages, unless a topic is named: ``topics={"imu": "/imu/data", ...}``):

* ``sensor_msgs/Imu`` → ``imu``; ``angular_velocity`` and ``linear_acceleration``
  are in the message's frame, ROS REP-103 FLU (x forward, y left, z up), and are
  turned into the body frame b (x forward, y right, z down): ``v_b = diag(1, -1, -1) v``.
  The orientation (REP-145: of that frame relative to ENU) becomes the log's
  ``reference`` attitude (``C_nb = C_ned_enu C_enu_flu C_flu_frd``), with NaN position,
  unless every orientation covariance is flagged unknown (-1).
* ``sensor_msgs/NavSatFix`` → ``receiver_pvt``: latitude/longitude (°→rad), altitude
  (above the WGS84 ellipsoid, as the message defines it), ``fix`` = ``status.status``
  (-1 no fix, 0 fix, 1 SBAS, 2 GBAS), 1σ from the ENU covariance when its type is known.
* ``sensor_msgs/LaserScan`` → ``laser`` (:class:`~mavpost.log.LaserScans`, the ROS angle
  convention kept); readings outside ``[range_min, range_max]`` or not finite → NaN.
* ``nav_msgs/Odometry`` → ``odometry``: the pose in the odometry frame (FLU-like,
  z up) turned to x forward, y right, z down (``x, -y, -z``; roll, -pitch, -yaw), the
  twist (body frame, FLU → FRD).

Time: the header stamp (ROS time, POSIX UTC) of each message, on the GPS scale with
the leap seconds of :mod:`mavpost.geo.time`; the bag's record time where a stamp is 0.
``meta.extra["rosbag"]`` lists every topic found (type, count) and which one each kind
uses; topics of other types are listed as not used.

Libraries: ``rosbags`` reads ROS 2 bags (and deserialises ROS 2 CDR); ``mcap`` reads
ROS 2 MCAP files.  ROS 1 bags are walked here record by record because rosbags refuses
the bags users have that are not pristine: a bag cut by a power loss (no index at the
end), an index record whose length field is wrong (the scan_tools demo bag), and the
pre-2.0 ``#ROSRECORD V1.2`` layout.  A cut bag is read to its last complete chunk (or
record) with a warning naming the byte and time where it stops.  ROS 1 message payloads
(little-endian, packed) are decoded with numpy gathers, all messages of a topic at once.
"""

from __future__ import annotations

import bz2
import struct
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import ConfigError, FormatError
from mavpost.formats.notes import cut_warning
from mavpost.geo.rotations import C_from_quat, euler_from_C
from mavpost.geo.time import gps_from_unix
from mavpost.log import (
    IMU,
    NAV_SOLUTION,
    ODOMETRY,
    RECEIVER_PVT,
    FlightLog,
    LaserScans,
    Metadata,
    NavSolution,
)

ROS1_MAGIC = b"#ROSBAG V2.0\n"
ROS1_V12_MAGIC = b"#ROSRECORD V1.2\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

KIND_TYPES: dict[str, str] = {
    "imu": "sensor_msgs/msg/Imu",
    "gnss": "sensor_msgs/msg/NavSatFix",
    "laser": "sensor_msgs/msg/LaserScan",
    "odometry": "nav_msgs/msg/Odometry",
}
"""The message type each kind of channel is read from."""

C_FRD_FLU = np.diag([1.0, -1.0, -1.0])
"""Rotation from ROS body axes (x forward, y left, z up) to mavpost's (x fwd, y right, z down)."""
C_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Rotation from ENU to NED axes."""


@dataclass
class _Topic:
    topic: str
    msgtype: str
    stamps_ns: list[int] = field(default_factory=list)  # record (receive) times
    raws: list[bytes] = field(default_factory=list)
    offsets: list[int] = field(default_factory=list)  # file byte of each message's record


class _CutError(Exception):
    def __init__(self, pos: int) -> None:
        super().__init__(pos)
        self.pos = pos


def _norm_type(t: str) -> str:
    """``sensor_msgs/LaserScan`` → ``sensor_msgs/msg/LaserScan``."""
    parts = t.strip().split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else t.strip()


# --- sniffing ----------------------------------------------------------------------------


def _mcap_library(head: bytes) -> str | None:
    """The ``library`` string of an MCAP header record, or None."""
    p = len(MCAP_MAGIC)
    if len(head) < p + 9 or head[p] != 0x01:
        return None
    q = p + 9
    if len(head) < q + 4:
        return None
    n = int.from_bytes(head[q:q + 4], "little")
    q += 4 + n
    if len(head) < q + 4:
        return None
    m = int.from_bytes(head[q:q + 4], "little")
    return head[q + 4:q + 4 + m].decode("utf-8", "replace")


def sniff(path: Path, head: bytes) -> bool:
    """True for a ROS 1 bag, a ROS 2 bag's SQLite file (``metadata.yaml`` beside it), a
    ROS 2 bag folder's MCAP file, or an MCAP file written by a ROS tool (not by mavpost)."""
    if head.startswith((ROS1_MAGIC, ROS1_V12_MAGIC)):
        return True
    if head.startswith(SQLITE_MAGIC):
        return path.with_name("metadata.yaml").is_file()
    if head.startswith(MCAP_MAGIC):
        lib = _mcap_library(head)
        if lib is not None and lib.startswith("mavpost"):
            return False
        beside = path.with_name("metadata.yaml").is_file()
        return beside or (lib is not None and b"ros2" in head[:64])
    return False


# --- ROS 1 record walk ---------------------------------------------------------------------


_U32 = struct.Struct("<I")


def _u32(buf: bytes, pos: int) -> int:
    """The little-endian uint32 at ``pos`` (0 when fewer than 4 bytes are there)."""
    return _U32.unpack_from(buf, pos)[0] if pos + 4 <= len(buf) else 0


def _record(path: Path, buf: bytes, pos: int, end: int
            ) -> tuple[dict[bytes, bytes], int, int]:
    """``(header fields, data start, data end)`` of the record at ``pos``; raises _CutError when
    the record runs past ``end``."""
    if pos + 4 > end:
        raise _CutError(pos)
    hlen = _u32(buf, pos)
    h0 = pos + 4
    if h0 + hlen + 4 > end:
        raise _CutError(pos)
    fields: dict[bytes, bytes] = {}
    q, hend = h0, h0 + hlen
    unpack = _U32.unpack_from
    while q < hend:
        n = unpack(buf, q)[0] if q + 4 <= hend else -1
        if n < 0 or q + 4 + n > hend:
            raise FormatError(path, f"byte {q}", "ROS bag record header is damaged "
                              "(a field runs past the header)")
        f = buf[q + 4:q + 4 + n]
        k = f.find(b"=")
        if k <= 0:
            raise FormatError(path, f"byte {q}", "ROS bag record header is damaged "
                              "(a field without name=value)")
        fields[f[:k]] = f[k + 1:]
        q += 4 + n
    dlen = _u32(buf, hend)
    d0 = hend + 4
    if d0 + dlen > end:
        raise _CutError(pos)
    return fields, d0, d0 + dlen


def _conn_fields(path: Path, data: bytes, pos: int) -> dict[bytes, bytes]:
    """The ``name=value`` fields of a connection record's data."""
    out: dict[bytes, bytes] = {}
    q = 0
    while q < len(data):
        n = _u32(data, q) if q + 4 <= len(data) else -1
        if n < 0 or q + 4 + n > len(data):
            raise FormatError(path, f"byte {pos}", "ROS bag connection record is damaged")
        f = data[q + 4:q + 4 + n]
        k = f.find(b"=")
        if k > 0:
            out[f[:k]] = f[k + 1:]
        q += 4 + n
    return out


def _time_ns(v: bytes) -> int:
    return _u32(v, 0) * 1_000_000_000 + _u32(v, 4)


def _decompress(path: Path, kind: bytes, data: bytes, size: int, pos: int) -> bytes:
    try:
        if kind == b"none":
            out = data
        elif kind == b"bz2":
            out = bz2.decompress(data)
        elif kind == b"lz4":
            import lz4.frame

            out = lz4.frame.decompress(data)
        else:
            raise FormatError(path, f"byte {pos}", f"chunk compression {kind!r} is unknown "
                              "(ROS bags use none, bz2 or lz4)")
    except FormatError:
        raise
    except Exception as err:
        raise FormatError(path, f"byte {pos}", f"a {kind.decode(errors='replace')} chunk "
                          f"does not decompress ({err}); the bag is damaged") from err
    if len(out) != size:
        raise FormatError(path, f"byte {pos}", f"chunk holds {len(out)} bytes, its header says "
                          f"{size}; the bag is damaged")
    return out


@dataclass
class _Walk:
    topics: dict[str, _Topic] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    chunks: int = 0
    version: str = "2.0"
    last_ns: int | None = None


def _add_msg(w: _Walk, conns: Mapping[Any, tuple[str, str]], key: Any, t_ns: int,
             raw: bytes, pos: int, path: Path) -> None:
    if key not in conns:
        raise FormatError(path, f"byte {pos}", "a message of an undeclared ROS connection; "
                          "the bag is damaged")
    topic, msgtype = conns[key]
    tp = w.topics.get(topic)
    if tp is None:
        tp = w.topics[topic] = _Topic(topic, msgtype)
    tp.stamps_ns.append(t_ns)
    tp.raws.append(raw)
    tp.offsets.append(pos)
    w.last_ns = t_ns if w.last_ns is None else max(w.last_ns, t_ns)


def _walk_v2(path: Path, buf: bytes) -> _Walk:
    w = _Walk()
    conns: dict[int, tuple[str, str]] = {}
    pos, end = len(ROS1_MAGIC), len(buf)
    while pos < end:
        try:
            f, d0, d1 = _record(path, buf, pos, end)
        except _CutError:
            w.warnings.append(cut_warning(path, pos, w.last_ns, "a ROS bag record",
                                          "read up to the last complete chunk"))
            break
        op = f.get(b"op", b"")
        nxt = d1
        if op == b"\x05":  # chunk
            size = _u32(f.get(b"size", b"\0\0\0\0"), 0)
            inner = _decompress(path, f.get(b"compression", b"none"), buf[d0:d1], size, pos)
            q = 0
            while q < len(inner):
                try:
                    g, e0, e1 = _record(path, inner, q, len(inner))
                except _CutError as err:
                    raise FormatError(path, f"byte {pos}", f"a record inside the chunk at byte "
                                      f"{pos} (offset {err.pos}) is cut; the bag is damaged"
                                      ) from None
                iop = g.get(b"op", b"")
                if iop == b"\x07":
                    c = _conn_fields(path, inner[e0:e1], pos)
                    conns[_u32(g.get(b"conn", b""), 0)] = (
                        g.get(b"topic", c.get(b"topic", b"")).decode(errors="replace"),
                        _norm_type(c.get(b"type", b"").decode(errors="replace")))
                elif iop == b"\x02":
                    _add_msg(w, conns, _u32(g.get(b"conn", b""), 0),
                             _time_ns(g.get(b"time", b"\0" * 8)), inner[e0:e1], pos, path)
                q = e1
            w.chunks += 1
        elif op == b"\x07":
            c = _conn_fields(path, buf[d0:d1], pos)
            conns.setdefault(_u32(f.get(b"conn", b""), 0), (
                f.get(b"topic", c.get(b"topic", b"")).decode(errors="replace"),
                _norm_type(c.get(b"type", b"").decode(errors="replace"))))
        elif op == b"\x04":  # index data: ver 1 holds count × (time u64, offset u32)
            count = _u32(f.get(b"count", b"\0\0\0\0"), 0)
            if _u32(f.get(b"ver", b"\0\0\0\0"), 0) == 1 and d1 - d0 != 12 * count:
                w.notes.append(f"index record at byte {pos} says {d1 - d0} data bytes for "
                               f"{count} entries ({12 * count} bytes); the entries were used")
                nxt = d0 + 12 * count
        elif op not in (b"\x03", b"\x06"):
            raise FormatError(path, f"byte {pos}", f"unknown ROS bag record op {op!r}; "
                              "the bag is damaged")
        pos = nxt
    return w


def _walk_v12(path: Path, buf: bytes) -> _Walk:
    w = _Walk(version="1.2")
    conns: dict[str, tuple[str, str]] = {}
    pos, end = len(ROS1_V12_MAGIC), len(buf)
    while pos < end:
        try:
            f, d0, d1 = _record(path, buf, pos, end)
        except _CutError:
            w.warnings.append(cut_warning(path, pos, w.last_ns, "a ROS bag record",
                                          "read up to the last complete record"))
            break
        op = f.get(b"op", b"")
        if op in (b"\x01", b"\x02"):
            topic = f.get(b"topic", b"").decode(errors="replace")
            conns.setdefault(topic, (topic,
                                     _norm_type(f.get(b"type", b"").decode(errors="replace"))))
            if op == b"\x02":
                t_ns = _u32(f.get(b"sec", b"\0" * 4), 0) * 1_000_000_000 + _u32(
                    f.get(b"nsec", b"\0" * 4), 0)
                _add_msg(w, conns, topic, t_ns, buf[d0:d1], pos, path)
        elif op not in (b"\x03", b"\x04"):
            raise FormatError(path, f"byte {pos}", f"unknown ROS bag (1.2) record op {op!r}; "
                              "the bag is damaged")
        pos = d1
    return w


# --- ROS 1 payload decoding (numpy gathers over all messages of a topic) -------------------


class _Payloads:
    """The raw messages of one topic, concatenated, with helpers to gather fields."""

    def __init__(self, path: Path, tp: _Topic) -> None:
        self.path, self.tp = path, tp
        lens = np.fromiter((len(r) for r in tp.raws), np.int64, len(tp.raws))
        self.start = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        self.end = self.start + lens
        self.buf = np.frombuffer(b"".join(tp.raws), np.uint8)

    def _check(self, off: np.ndarray, nbytes: int | np.ndarray) -> None:
        bad = np.flatnonzero(off + nbytes > self.end)
        if bad.size:
            k = int(bad[0])
            raise FormatError(self.path, f"byte {self.tp.offsets[k]}",
                              f"a {self.tp.msgtype} message on {self.tp.topic} is too short "
                              f"({int(self.end[k] - self.start[k])} bytes); the bag is damaged")

    def gather(self, off: np.ndarray, dtype: str, count: int) -> np.ndarray:
        """(N, count) values of ``dtype`` starting at byte ``off`` (N,) of each message."""
        size = np.dtype(dtype).itemsize * count
        self._check(off, size)
        idx = off[:, None] + np.arange(size)[None, :]
        return self.buf[idx].copy().view(dtype).reshape(len(off), count)

    def string_end(self, off: np.ndarray) -> np.ndarray:
        """Byte after a (u32 length, bytes) string that starts at ``off``."""
        n = self.gather(off, "<u4", 1)[:, 0].astype(np.int64)
        self._check(off + 4, n)
        return off + 4 + n


def _header(p: _Payloads) -> tuple[np.ndarray, np.ndarray]:
    """(stamps ns (N,), offset after the header (N,)) of ROS 1 messages with a Header."""
    st = p.gather(p.start + 4, "<u4", 2).astype(np.int64)
    return st[:, 0] * 1_000_000_000 + st[:, 1], p.string_end(p.start + 12)


def _ros1_imu(p: _Payloads) -> dict[str, np.ndarray]:
    ns, off = _header(p)
    v = p.gather(off, "<f8", 37)
    return {"ns": ns, "q_xyzw": v[:, 0:4], "q_cov0": v[:, 4], "w": v[:, 13:16], "a": v[:, 25:28]}


def _ros1_fix(p: _Payloads) -> dict[str, np.ndarray]:
    ns, off = _header(p)
    status = p.gather(off, "<i1", 1)[:, 0]
    v = p.gather(off + 3, "<f8", 12)
    ctype = p.gather(off + 99, "<u1", 1)[:, 0]
    return {"ns": ns, "status": status.astype(np.int32), "lla": v[:, 0:3], "cov": v[:, 3:12],
            "cov_type": ctype.astype(np.int32)}


def _ros1_odom(p: _Payloads) -> dict[str, np.ndarray]:
    ns, off = _header(p)
    off2 = p.string_end(off)
    v = p.gather(off2, "<f8", 85)
    return {"ns": ns, "pos": v[:, 0:3], "q_xyzw": v[:, 3:7], "lin": v[:, 43:46],
            "ang": v[:, 46:49]}


def _ros1_scan(p: _Payloads) -> dict[str, Any]:
    ns, off = _header(p)
    hdr = p.gather(off, "<f4", 7).astype(np.float64)
    n = p.gather(off + 28, "<u4", 1)[:, 0].astype(np.int64)
    return {"ns": ns, "hdr": hdr, "n": n, "ranges_at": off + 32, "payloads": p}


_ROS1_DECODERS: dict[str, Callable[[_Payloads], dict[str, Any]]] = {
    KIND_TYPES["imu"]: _ros1_imu,
    KIND_TYPES["gnss"]: _ros1_fix,
    KIND_TYPES["odometry"]: _ros1_odom,
    KIND_TYPES["laser"]: _ros1_scan,
}


# --- ROS 2 (rosbags objects) -----------------------------------------------------------------


def _stamp_ns(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _ros2_arrays(kind: str, msgs: Sequence[Any]) -> dict[str, Any]:
    """The same arrays as the ROS 1 decoders, from deserialised ROS 2 messages."""
    ns = np.array([_stamp_ns(m) for m in msgs], dtype=np.int64)
    if kind == "imu":
        return {"ns": ns,
                "q_xyzw": np.array([[m.orientation.x, m.orientation.y, m.orientation.z,
                                     m.orientation.w] for m in msgs], float).reshape(-1, 4),
                "q_cov0": np.array([m.orientation_covariance[0] for m in msgs], float),
                "w": np.array([[m.angular_velocity.x, m.angular_velocity.y,
                                m.angular_velocity.z] for m in msgs], float).reshape(-1, 3),
                "a": np.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                                m.linear_acceleration.z] for m in msgs], float).reshape(-1, 3)}
    if kind == "gnss":
        return {"ns": ns, "status": np.array([m.status.status for m in msgs], np.int32),
                "lla": np.array([[m.latitude, m.longitude, m.altitude] for m in msgs],
                                float).reshape(-1, 3),
                "cov": np.array([list(m.position_covariance) for m in msgs], float).reshape(-1, 9),
                "cov_type": np.array([m.position_covariance_type for m in msgs], np.int32)}
    if kind == "odometry":
        return {"ns": ns,
                "pos": np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                                  m.pose.pose.position.z] for m in msgs], float).reshape(-1, 3),
                "q_xyzw": np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                                     m.pose.pose.orientation.z, m.pose.pose.orientation.w]
                                    for m in msgs], float).reshape(-1, 4),
                "lin": np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y,
                                  m.twist.twist.linear.z] for m in msgs], float).reshape(-1, 3),
                "ang": np.array([[m.twist.twist.angular.x, m.twist.twist.angular.y,
                                  m.twist.twist.angular.z] for m in msgs], float).reshape(-1, 3)}
    hdr = np.array([[m.angle_min, m.angle_max, m.angle_increment, m.time_increment,
                     m.scan_time, m.range_min, m.range_max] for m in msgs], float).reshape(-1, 7)
    return {"ns": ns, "hdr": hdr, "n": np.array([len(m.ranges) for m in msgs], np.int64),
            "ranges_list": [np.asarray(m.ranges, dtype=np.float64) for m in msgs]}


# --- arrays → tables ----------------------------------------------------------------------------


def _t_gps(ns: np.ndarray, rec_ns: np.ndarray) -> np.ndarray:
    use = np.where(ns > 0, ns, rec_ns)
    return np.asarray(gps_from_unix(use * 1e-9), dtype=np.float64)


def _C_nb_from_ros(q_xyzw: np.ndarray) -> np.ndarray:
    """(N, 3, 3) C_nb (NED, body FRD) of ROS orientations (ENU, body FLU) ``[x, y, z, w]``."""
    q = np.column_stack([q_xyzw[:, 3], q_xyzw[:, 0], q_xyzw[:, 1], q_xyzw[:, 2]])
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    q = np.divide(q, norm, out=np.full_like(q, np.nan), where=norm > 0)
    C_enu_flu = np.asarray(C_from_quat(q)).reshape(-1, 3, 3)
    return C_NED_ENU @ C_enu_flu @ C_FRD_FLU.T


def _imu_table(a: Mapping[str, Any], t: np.ndarray) -> tuple[pd.DataFrame, NavSolution | None]:
    w_b, f_b = a["w"] @ C_FRD_FLU.T, a["a"] @ C_FRD_FLU.T
    imu = IMU.make({"t_gps_s": t, "gyro_x_rps": w_b[:, 0], "gyro_y_rps": w_b[:, 1],
                    "gyro_z_rps": w_b[:, 2], "acc_x_mps2": f_b[:, 0], "acc_y_mps2": f_b[:, 1],
                    "acc_z_mps2": f_b[:, 2]})
    has_att = (a["q_cov0"] != -1.0) & (np.abs(a["q_xyzw"]).sum(axis=1) > 0)
    if not has_att.any():
        return imu, None
    roll, pitch, yaw = euler_from_C(_C_nb_from_ros(a["q_xyzw"][has_att]))
    nan = np.full(int(has_att.sum()), np.nan)
    ref = NAV_SOLUTION.make({"t_gps_s": t[has_att], "lat_rad": nan, "lon_rad": nan, "h_m": nan,
                             "vn_mps": nan, "ve_mps": nan, "vd_mps": nan, "roll_rad": roll,
                             "pitch_rad": pitch, "yaw_rad": yaw})
    return imu, NavSolution(ref, "imu_orientation", {"source": "sensor_msgs/Imu orientation",
                                                     "point": "imu"})


def _fix_table(a: Mapping[str, Any], t: np.ndarray) -> pd.DataFrame:
    lla, cov, ctype = a["lla"], a["cov"], a["cov_type"]
    known = ctype > 0
    h_acc = np.where(known, np.sqrt(np.clip(0.5 * (cov[:, 0] + cov[:, 4]), 0, None)), np.nan)
    v_acc = np.where(known, np.sqrt(np.clip(cov[:, 8], 0, None)), np.nan)
    return RECEIVER_PVT.make({"t_gps_s": t, "lat_rad": np.radians(lla[:, 0]),
                              "lon_rad": np.radians(lla[:, 1]), "h_m": lla[:, 2],
                              "fix": a["status"], "h_acc_m": h_acc, "v_acc_m": v_acc})


def _odom_table(a: Mapping[str, Any], t: np.ndarray) -> pd.DataFrame:
    pos = a["pos"] @ C_FRD_FLU.T
    C = _C_nb_from_ros(a["q_xyzw"])
    # the odometry frame is a local z-up frame: turn it like the body (x fwd, y right, z down)
    C_ob = np.einsum("ij,njk->nik", C_FRD_FLU @ C_NED_ENU.T, C)
    roll, pitch, yaw = euler_from_C(C_ob)
    lin, ang = a["lin"] @ C_FRD_FLU.T, a["ang"] @ C_FRD_FLU.T
    return ODOMETRY.make({"t_gps_s": t, "x_o_m": pos[:, 0], "y_o_m": pos[:, 1],
                          "z_o_m": pos[:, 2], "roll_rad": roll, "pitch_rad": pitch,
                          "yaw_rad": yaw, "vx_b_mps": lin[:, 0], "vy_b_mps": lin[:, 1],
                          "vz_b_mps": lin[:, 2], "wx_b_rps": ang[:, 0], "wy_b_rps": ang[:, 1],
                          "wz_b_rps": ang[:, 2]})


def _scan_layout_rows(a: Mapping[str, Any]) -> tuple[np.ndarray, tuple[int, float, float]]:
    """Rows with the most common beam layout (count, first angle, increment) and that layout."""
    hdr, n = a["hdr"], a["n"]
    keys = [(int(k), round(float(h[0]), 6), round(float(h[2]), 9)) for k, h in zip(n, hdr,
                                                                                    strict=True)]
    counts: dict[tuple[int, float, float], int] = defaultdict(int)
    for k in keys:
        counts[k] += 1
    best = max(counts, key=lambda k: counts[k])
    rows = np.array([k == best for k in keys], dtype=bool)
    return rows, best


def _laser(path: Path, a: Mapping[str, Any], t: np.ndarray, warnings: list[str], topic: str
           ) -> LaserScans:
    rows, (n_beams, _, _) = _scan_layout_rows(a)
    if not rows.all():
        warnings.append(f"{path}: {int((~rows).sum())} scans on {topic} have another beam "
                        f"layout than the other {int(rows.sum())} and were left out")
    idx = np.flatnonzero(rows)
    if "payloads" in a:
        p: _Payloads = a["payloads"]
        ranges = p.gather(a["ranges_at"][idx], "<f4", n_beams).astype(np.float64) if n_beams \
            else np.zeros((idx.size, 0))
    else:
        ranges = np.array([a["ranges_list"][i] for i in idx], dtype=np.float64).reshape(
            idx.size, n_beams)
    hdr = a["hdr"][idx]
    rmin, rmax = hdr[:, 5:6], hdr[:, 6:7]
    bad = ~np.isfinite(ranges) | (ranges < rmin) | (ranges > rmax)
    ranges[bad] = np.nan
    h0 = hdr[0]
    angles = h0[0] + h0[2] * np.arange(n_beams)
    return LaserScans(t_gps_s=t[idx], angles_rad=angles, ranges_m=ranges,
                      max_range_m=float(h0[6]))


# --- reading --------------------------------------------------------------------------------


def _select(path: Path, topics: Mapping[str, tuple[str, int]],
            override: Mapping[str, str]) -> dict[str, str]:
    """Kind → topic: the override, else the topic of the kind's type with most messages."""
    unknown_kinds = sorted(set(override) - set(KIND_TYPES))
    if unknown_kinds:
        raise ConfigError(f"topic kinds {unknown_kinds} are unknown; use "
                          f"{', '.join(KIND_TYPES)}")
    out: dict[str, str] = {}
    listing = ", ".join(f"{t} ({ty})" for t, (ty, _) in topics.items()) or "none"
    for kind, msgtype in KIND_TYPES.items():
        if kind in override:
            name = override[kind]
            if name not in topics:
                raise ConfigError(f"{path}: no topic {name!r} for {kind}; topics: {listing}")
            if topics[name][0] != msgtype:
                raise ConfigError(f"{path}: topic {name!r} is {topics[name][0]}, not {msgtype} "
                                  f"as {kind} needs")
            out[kind] = name
            continue
        cands = [(n, tn) for tn, (ty, n) in topics.items() if ty == msgtype and n > 0]
        if cands:
            out[kind] = max(cands)[1]
    return out


def _assemble(path: Path, kinds: Mapping[str, tuple[str, dict[str, Any], np.ndarray]],
              topics: Mapping[str, tuple[str, int]], selected: Mapping[str, str],
              warnings: list[str], extra: dict[str, Any]) -> FlightLog:
    fields: dict[str, Any] = {}
    for kind, (topic, arrays, rec_ns) in kinds.items():
        t = _t_gps(arrays["ns"], rec_ns)
        if kind == "imu":
            fields["imu"], ref = _imu_table(arrays, t)
            if ref is not None:
                fields["reference"] = ref
        elif kind == "gnss":
            fields["receiver_pvt"] = _fix_table(arrays, t)
        elif kind == "odometry":
            fields["odometry"] = _odom_table(arrays, t)
        else:
            fields["laser"] = _laser(path, arrays, t, warnings, topic)
    used = set(selected.values())
    extra.update({"topics": {n: {"type": ty, "messages": c} for n, (ty, c) in topics.items()},
                  "used": dict(selected),
                  "not_used": sorted(n for n in topics if n not in used),
                  "time": "header stamps (ROS time, UTC) on the GPS scale"})
    meta = Metadata(sources=(str(path),), extra={"format": "rosbag", "rosbag": extra,
                                                 "warnings": warnings})
    return FlightLog(meta=meta, **fields)


def _read_ros1(path: Path, topics: Mapping[str, str]) -> FlightLog:
    try:
        buf = path.read_bytes()
    except OSError as err:
        raise FormatError(path, "", f"cannot read the file ({err.strerror})") from err
    if buf.startswith(ROS1_MAGIC):
        w = _walk_v2(path, buf)
    elif buf.startswith(ROS1_V12_MAGIC):
        w = _walk_v12(path, buf)
    else:
        raise FormatError(path, "byte 0", "not a ROS 1 bag (no #ROSBAG V2.0 header)")
    found = {n: (tp.msgtype, len(tp.raws)) for n, tp in w.topics.items()}
    selected = _select(path, found, topics)
    kinds: dict[str, tuple[str, dict[str, Any], np.ndarray]] = {}
    for kind, name in selected.items():
        tp = w.topics[name]
        arrays = _ROS1_DECODERS[tp.msgtype](_Payloads(path, tp))
        kinds[kind] = (name, arrays, np.asarray(tp.stamps_ns, dtype=np.int64))
    extra: dict[str, Any] = {"bag_format": f"ROS 1 bag {w.version}", "chunks": w.chunks}
    if w.notes:
        extra["notes"] = w.notes
    return _assemble(path, kinds, found, selected, list(w.warnings), extra)


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _read_ros2_mcap(path: Path, topics: Mapping[str, str]) -> FlightLog:
    """A ROS 2 MCAP file, with the mcap library (linear read: a cut file is read to its
    last complete record) and rosbags' CDR deserialiser."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    store = _typestore()
    schemas: dict[int, str] = {}
    chans: dict[int, tuple[str, str]] = {}
    msgs: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    warnings: list[str] = []
    last_ns: int | None = None
    with path.open("rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    chans[rec.id] = (rec.topic, _norm_type(schemas.get(rec.schema_id, "")))
                elif isinstance(rec, Message) and rec.channel_id in chans:
                    msgs[chans[rec.channel_id][0]].append((rec.log_time, rec.data))
                    last_ns = rec.log_time if last_ns is None else max(last_ns, rec.log_time)
        except (McapError, EOFError, ValueError, KeyError, OSError, struct.error) as err:
            pos = f.tell()
            if not msgs:
                raise FormatError(path, f"byte {pos}", "no complete MCAP chunk or message "
                                  f"before the file ends or breaks ({type(err).__name__} "
                                  f"{err}); nothing can be read") from err
            warnings.append(cut_warning(path, pos, last_ns, "an MCAP record",
                                        "read up to the last complete record"))
    found = {tp: (ty, len(msgs.get(tp, []))) for tp, ty in chans.values()}
    selected = _select(path, found, topics)
    kinds: dict[str, tuple[str, dict[str, Any], np.ndarray]] = {}
    for kind, name in selected.items():
        msgtype = found[name][0]
        objs = []
        for k, (_, data) in enumerate(msgs[name]):
            try:
                objs.append(store.deserialize_cdr(data, msgtype))
            except Exception as err:
                raise FormatError(path, f"message {k} on {name}", f"a {msgtype} message does "
                                  f"not decode ({err}); the file is damaged") from err
        rec_ns = np.array([t for t, _ in msgs[name]], dtype=np.int64)
        kinds[kind] = (name, _ros2_arrays(kind, objs), rec_ns)
    return _assemble(path, kinds, found, selected, warnings, {"bag_format": "ROS 2 MCAP"})


def _read_ros2_bag(path: Path, topics: Mapping[str, str]) -> FlightLog:
    """A ROS 2 bag folder (SQLite 3 or MCAP storage with metadata.yaml), with rosbags."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    folder = path.parent
    try:
        with AnyReader([folder], default_typestore=_typestore()) as r:
            conns = {c.topic: c for c in r.connections}
            found = {c.topic: (_norm_type(c.msgtype), int(c.msgcount)) for c in r.connections}
            selected = _select(path, found, topics)
            kinds: dict[str, tuple[str, dict[str, Any], np.ndarray]] = {}
            for kind, name in selected.items():
                rec, objs = [], []
                for c, t, raw in r.messages(connections=[conns[name]]):
                    rec.append(t)
                    objs.append(r.deserialize(raw, c.msgtype))
                kinds[kind] = (name, _ros2_arrays(kind, objs), np.asarray(rec, dtype=np.int64))
    except AnyReaderError as err:
        raise FormatError(folder, "", f"not a readable ROS 2 bag ({err})") from err
    except (ConfigError, FormatError):
        raise
    except Exception as err:
        raise FormatError(folder, "", f"the ROS 2 bag is damaged ({type(err).__name__}: "
                          f"{err})") from err
    return _assemble(path, kinds, found, selected, [], {"bag_format": "ROS 2 bag"})


def read_bag(path: str | Path, topics: Mapping[str, str] | None = None) -> FlightLog:
    """Read a ROS 1 bag, a ROS 2 bag (its ``.db3``/``.mcap`` file) or a ROS 2 MCAP file.

    Args:
        path: the bag file.
        topics: topic to use per kind (``imu``, ``gnss``, ``laser``, ``odometry``); a kind
            not named takes the topic of its type with the most messages.
    Returns:
        a FlightLog with ``imu`` (+ ``reference`` attitude), ``receiver_pvt``, ``laser``
        and ``odometry`` as the bag holds them; ``meta.extra["rosbag"]`` lists topics found,
        used and not used; ``meta.extra["warnings"]`` a cut end or dropped scans.
    Raises:
        FormatError: unreadable from the start, or damaged inside a record.
        ConfigError: a named topic that is not there or has the wrong type.
    """
    p = Path(path)
    sel = dict(topics or {})
    try:
        with p.open("rb") as f:
            head = f.read(64)
    except OSError as err:
        raise FormatError(p, "", f"cannot read the file ({err.strerror})") from err
    if head.startswith((ROS1_MAGIC, ROS1_V12_MAGIC)):
        return _read_ros1(p, sel)
    if head.startswith(SQLITE_MAGIC) or (head.startswith(MCAP_MAGIC)
                                         and p.with_name("metadata.yaml").is_file()):
        return _read_ros2_bag(p, sel)
    if head.startswith(MCAP_MAGIC):
        return _read_ros2_mcap(p, sel)
    raise FormatError(p, "byte 0", "not a ROS bag (no ROS 1 header, SQLite or MCAP magic)")


def read(path: str | Path, topics: Mapping[str, str] | None = None) -> FlightLog:
    """Registry entry: :func:`read_bag`."""
    return read_bag(path, topics)

