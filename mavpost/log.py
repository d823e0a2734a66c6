"""The data model: :class:`FlightLog`, :class:`NavSolution` and their table schemas.

Every table is a pandas DataFrame whose columns carry their unit in their name and
whose first column is ``t_gps_s`` (continuous GPS seconds since 1980-01-06, see
:mod:`mavpost`).  The schemas below are the only place where column names are
defined; readers produce them, algorithms consume them, and
:func:`require_columns` checks them at every boundary.

GNSS observations are in long form: one row per epoch, satellite and signal.

GNSS time tags are **receiver time**: ``t_gps_s`` of an observation is the receiver's
clock reading t_r = t + δt_r, with δt_r the receiver clock offset (receiver − GPS
time; :data:`EPOCHS` ``rcv_clock_s``, from the file or SPP).  The signal was received
at GPS time t = t_r − δt_r; an estimator evaluates its state (position, attitude for
the lever arm) at that time, i.e. at t_r − δt_r, or, equivalently to first order, at t_r
with the position moved by −v δt_r (0.03 m at 30 m/s and 1 ms).  The pseudorange holds
c·δt_r (the estimator's clock state); satellite states at transmission come from the
pseudorange and do not depend on δt_r.  IMU and other sensor time tags are GPS time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import DataError, SchemaError
from mavpost.geo.frames import ecef_from_lla


@dataclass(frozen=True)
class Column:
    """One column of a table schema: name (with unit), numpy dtype, meaning."""

    name: str
    dtype: str
    doc: str
    required: bool = True


@dataclass(frozen=True)
class Schema:
    """A named, ordered set of columns."""

    name: str
    columns: tuple[Column, ...]
    doc: str = ""

    @property
    def names(self) -> list[str]:
        """Every column name, in schema order."""
        return [c.name for c in self.columns]

    @property
    def required(self) -> list[str]:
        """The names of the columns a table must have, in schema order."""
        return [c.name for c in self.columns if c.required]

    def empty(self) -> pd.DataFrame:
        """An empty table with every column of this schema, in order and dtype."""
        return pd.DataFrame({c.name: np.array([], dtype=c.dtype) for c in self.columns})

    def make(self, data: Mapping[str, Any]) -> pd.DataFrame:
        """Build a table from column arrays; required columns must be present,
        optional ones are filled with NaN/0 when absent; extra columns are kept after."""
        missing = [n for n in self.required if n not in data]
        if missing:
            raise SchemaError(f"{self.name} table: missing columns {missing}")
        n = len(next(iter(data.values()))) if data else 0
        out: dict[str, Any] = {}
        for c in self.columns:
            if c.name in data:
                out[c.name] = np.asarray(data[c.name]).astype(c.dtype, copy=False)
            else:
                kind = np.dtype(c.dtype).kind
                fill: Any = np.nan if kind == "f" else ("" if kind in "OU" else 0)
                out[c.name] = np.full(n, fill, dtype=c.dtype)
        for k, v in data.items():
            if k not in out:
                out[k] = v
        return pd.DataFrame(out)


def require_columns(df: pd.DataFrame, schema: Schema, source: str = "") -> None:
    """Raise :class:`SchemaError` if ``df`` lacks a required column of ``schema``."""
    missing = [n for n in schema.required if n not in df.columns]
    if missing:
        where = f" from {source}" if source else ""
        raise SchemaError(
            f"{schema.name} table{where} lacks columns {missing}; "
            f"it needs {schema.required}"
        )


def _cols(*spec: tuple[str, str, str] | tuple[str, str, str, bool]) -> tuple[Column, ...]:
    return tuple(Column(*s) for s in spec)


# --- sensor tables -------------------------------------------------------------

IMU = Schema(
    "imu",
    _cols(
        ("t_gps_s", "f8", "end of the sample interval, GPS time"),
        ("gyro_x_rps", "f8", "angular rate omega_ib_b, mean over the interval, x"),
        ("gyro_y_rps", "f8", "angular rate omega_ib_b, y"),
        ("gyro_z_rps", "f8", "angular rate omega_ib_b, z"),
        ("acc_x_mps2", "f8", "specific force f_ib_b, mean over the interval, x"),
        ("acc_y_mps2", "f8", "specific force f_ib_b, y"),
        ("acc_z_mps2", "f8", "specific force f_ib_b, z"),
        ("temp_degc", "f8", "sensor temperature (NaN when not logged)", False),
        ("sat_flags", "u1", "saturation bits: 1,2,4 gyro x,y,z; 8,16,32 acc x,y,z", False),
    ),
    "IMU samples as mean rates over the sample interval ending at t_gps_s "
    "(multiply by the interval for increments), body frame b.",
)
IMU_GYRO = ["gyro_x_rps", "gyro_y_rps", "gyro_z_rps"]
IMU_ACC = ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]

# RINEX loss-of-lock indicator bits (RINEX 3.05 §5.3), used by every GNSS reader.
LLI_LOSS_OF_LOCK = 1
LLI_HALF_CYCLE = 2

GNSS_OBS = Schema(
    "gnss_obs",
    _cols(
        ("t_gps_s", "f8", "receiver epoch time tag, GPS time"),
        ("sat", "U3", "satellite id, RINEX style: system letter + 2-digit number, e.g. G05"),
        ("signal", "U2", "RINEX 3 band + attribute, e.g. 1C (GPS L1 C/A)"),
        ("pr_m", "f8", "pseudorange (NaN when absent)"),
        ("cp_cyc", "f8", "carrier phase, cycles (NaN when absent)"),
        ("dop_hz", "f8", "Doppler, Hz, positive for approaching satellites (NaN when absent)"),
        ("cn0_dbhz", "f8", "carrier-to-noise density (NaN when absent)"),
        ("lli", "u1", "loss-of-lock indicator bits of the phase: 1 lost lock, 2 half cycle"),
        ("ssi", "u1", "RINEX signal strength indicator 1..9 (0 unknown)", False),
        ("freq_hz", "f8", "carrier frequency of the signal"),
    ),
    "GNSS observations, long form: one row per epoch, satellite and signal.",
)

EPOCHS = Schema(
    "gnss_epochs",
    _cols(
        ("t_gps_s", "f8", "receiver epoch time tag, GPS time"),
        ("flag", "u1", "RINEX epoch flag (0 ok, 1 power failure, >1 events)"),
        ("rcv_clock_s", "f8", "receiver clock offset δt_r = receiver − GPS time, s: given in "
         "the file, or the SPP estimate (NaN when absent)", False),
        ("n_sat", "i4", "satellites in the epoch record"),
    ),
    "GNSS epoch records (one row per epoch).",
)

# Broadcast ephemeris for GPS, Galileo, BeiDou, QZSS (Keplerian form).  All times
# are GPS time in continuous seconds (BeiDou BDT and Galileo GST already converted).
EPHEMERIS = Schema(
    "ephemeris",
    _cols(
        ("sat", "U3", "satellite id"),
        ("t_toc_s", "f8", "time of clock, GPS time"),
        ("t_toe_s", "f8", "time of ephemeris, GPS time"),
        ("t_tx_s", "f8", "transmission time of the message, GPS time (NaN unknown)", False),
        ("af0_s", "f8", "clock bias"),
        ("af1_sps", "f8", "clock drift"),
        ("af2_sps2", "f8", "clock drift rate"),
        ("iode", "i4", "issue of data, ephemeris (IODnav for Galileo, AODE for BeiDou)"),
        ("iodc", "i4", "issue of data, clock (AODC for BeiDou)", False),
        ("crs_m", "f8", "sine harmonic correction to the orbit radius"),
        ("crc_m", "f8", "cosine harmonic correction to the orbit radius"),
        ("cus_rad", "f8", "sine harmonic correction to the argument of latitude"),
        ("cuc_rad", "f8", "cosine harmonic correction to the argument of latitude"),
        ("cis_rad", "f8", "sine harmonic correction to the inclination"),
        ("cic_rad", "f8", "cosine harmonic correction to the inclination"),
        ("delta_n_rps", "f8", "mean motion difference"),
        ("m0_rad", "f8", "mean anomaly at t_toe"),
        ("ecc", "f8", "eccentricity"),
        ("sqrt_a_sqrtm", "f8", "square root of the semi-major axis"),
        ("omega0_rad", "f8", "longitude of the ascending node at the weekly epoch"),
        ("i0_rad", "f8", "inclination at t_toe"),
        ("omega_rad", "f8", "argument of perigee"),
        ("omega_dot_rps", "f8", "rate of right ascension"),
        ("idot_rps", "f8", "rate of inclination"),
        ("week", "i4", "week number as broadcast (GPS week; Galileo GAL week; BDT week)"),
        ("toe_sow", "f8", "time of ephemeris, seconds of the system's week as broadcast"),
        ("accuracy_m", "f8", "URA / SISA"),
        ("health", "i4", "satellite health (0 healthy)"),
        ("tgd_s", "f8", "group delay TGD (GPS/QZSS), BGD E5a/E1 (Galileo), TGD1 B1/B3 (BDS)"),
        ("tgd2_s", "f8", "BGD E5b/E1 (Galileo), TGD2 B2/B3 (BeiDou); NaN otherwise", False),
        ("fit_h", "f8", "fit interval, hours (NaN when not given)", False),
        ("data_source", "i4", "Galileo data source bits (I/NAV 1, F/NAV 2); 0 otherwise", False),
        ("l2_codes", "f8", "GPS/QZSS codes on L2 channel as broadcast (NaN when not given)",
         False),
        ("l2p_flag", "f8", "GPS/QZSS L2 P data flag as broadcast (NaN when not given)", False),
    ),
    "Broadcast Keplerian ephemerides, one row per record.",
)

GLONASS_EPHEMERIS = Schema(
    "glonass_ephemeris",
    _cols(
        ("sat", "U3", "satellite id (R.. or S..)"),
        ("t_toc_s", "f8", "reference time of the state, GPS time"),
        ("tau_n_s", "f8", "clock bias -TauN (RINEX sign: the value added to the clock)"),
        ("gamma_n", "f8", "relative frequency bias +GammaN"),
        ("x_m", "f8", "ECEF (PZ-90 / WGS84 for SBAS) position x"),
        ("y_m", "f8", "position y"),
        ("z_m", "f8", "position z"),
        ("vx_mps", "f8", "velocity x"),
        ("vy_mps", "f8", "velocity y"),
        ("vz_mps", "f8", "velocity z"),
        ("ax_mps2", "f8", "lunisolar acceleration x"),
        ("ay_mps2", "f8", "acceleration y"),
        ("az_mps2", "f8", "acceleration z"),
        ("health", "i4", "health"),
        ("freq_num", "i4", "GLONASS frequency channel k (0 for SBAS)"),
    ),
    "Broadcast state-vector ephemerides of GLONASS and SBAS, one row per record.",
)

RECEIVER_PVT = Schema(
    "receiver_pvt",
    _cols(
        ("t_gps_s", "f8", "solution time, GPS time"),
        ("lat_rad", "f8", "geodetic latitude, WGS84"),
        ("lon_rad", "f8", "longitude"),
        ("h_m", "f8", "ellipsoidal height"),
        ("vn_mps", "f8", "velocity north (NaN when absent)", False),
        ("ve_mps", "f8", "velocity east", False),
        ("vd_mps", "f8", "velocity down", False),
        ("fix", "i4", "fix type / quality as the source gives it", False),
        ("n_sat", "i4", "satellites used", False),
        ("h_acc_m", "f8", "horizontal accuracy estimate 1σ", False),
        ("v_acc_m", "f8", "vertical accuracy estimate 1σ", False),
        ("vel_acc_mps", "f8", "velocity (speed) accuracy estimate 1σ, as the receiver "
         "gives it (u-blox sAcc)", False),
    ),
    "Position/velocity solutions computed by a receiver (for logs without raw data).",
)

BARO = Schema(
    "baro",
    _cols(
        ("t_gps_s", "f8", "sample time, GPS time"),
        ("pressure_pa", "f8", "static pressure"),
        ("temp_degc", "f8", "temperature", False),
        ("alt_m", "f8", "barometric altitude as logged", False),
    ),
    "Barometer samples.",
)

AIRSPEED = Schema(
    "airspeed",
    _cols(
        ("t_gps_s", "f8", "sample time, GPS time"),
        ("ias_mps", "f8", "indicated airspeed"),
        ("tas_mps", "f8", "true airspeed", False),
        ("dp_pa", "f8", "differential (impact) pressure", False),
    ),
    "Airspeed samples.",
)

ODOMETRY = Schema(
    "odometry",
    _cols(
        ("t_gps_s", "f8", "sample time, GPS time"),
        ("x_o_m", "f8", "position in the odometry frame o (x forward at the start, y right, "
         "z down)"),
        ("y_o_m", "f8", "position y in o"),
        ("z_o_m", "f8", "position z in o"),
        ("roll_rad", "f8", "Euler roll of C_ob (3-2-1)"),
        ("pitch_rad", "f8", "Euler pitch of C_ob"),
        ("yaw_rad", "f8", "Euler yaw of C_ob"),
        ("vx_b_mps", "f8", "velocity, body frame, x", False),
        ("vy_b_mps", "f8", "velocity, body frame, y", False),
        ("vz_b_mps", "f8", "velocity, body frame, z", False),
        ("wx_b_rps", "f8", "angular rate, body frame, x", False),
        ("wy_b_rps", "f8", "angular rate, body frame, y", False),
        ("wz_b_rps", "f8", "angular rate, body frame, z", False),
    ),
    "Wheel or visual odometry: pose in a local frame fixed at its start, twist in the body.",
)

# --- navigation solution ------------------------------------------------------

NAV_SOLUTION = Schema(
    "nav_solution",
    _cols(
        ("t_gps_s", "f8", "solution time, GPS time"),
        ("lat_rad", "f8", "geodetic latitude of the body (IMU) point, WGS84"),
        ("lon_rad", "f8", "longitude"),
        ("h_m", "f8", "ellipsoidal height"),
        ("vn_mps", "f8", "velocity v_eb_n, north"),
        ("ve_mps", "f8", "velocity east"),
        ("vd_mps", "f8", "velocity down"),
        ("roll_rad", "f8", "Euler roll of C_nb (3-2-1); NaN when not estimated"),
        ("pitch_rad", "f8", "Euler pitch"),
        ("yaw_rad", "f8", "Euler yaw, (-π, π]"),
        ("pn_sigma_m", "f8", "1σ position north", False),
        ("pe_sigma_m", "f8", "1σ position east", False),
        ("pd_sigma_m", "f8", "1σ position down", False),
        ("vn_sigma_mps", "f8", "1σ velocity north", False),
        ("ve_sigma_mps", "f8", "1σ velocity east", False),
        ("vd_sigma_mps", "f8", "1σ velocity down", False),
        ("roll_sigma_rad", "f8", "1σ roll", False),
        ("pitch_sigma_rad", "f8", "1σ pitch", False),
        ("yaw_sigma_rad", "f8", "1σ yaw", False),
    ),
    "What every estimator returns.  Estimated sensor states (gyro bias bg_x_rps, "
    "accelerometer bias ba_x_mps2, receiver clock clk_m, drift clk_drift_mps, ...) "
    "follow as extra columns.",
)


POINT_KINDS = ("body", "antenna")


@dataclass(frozen=True)
class SolutionPoint:
    """Which point of the vehicle a solution's positions and velocities describe.

    Attributes:
        kind: ``"body"`` (the IMU / body-frame origin b) or ``"antenna"`` (the GNSS
            antenna phase centre a).
        lever_arm_ba_b_m: (3,) the lever arm l_ba_b from b to a, body frame, m, when
            known (None otherwise): r_ea_e = r_eb_e + C_eb l_ba_b.
    """

    kind: str = "body"
    lever_arm_ba_b_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in POINT_KINDS:
            raise SchemaError(f"solution point {self.kind!r}: use one of {POINT_KINDS}")


@dataclass(frozen=True)
class NavSolution:
    """A navigation solution: the table plus who made it.

    Attributes:
        table: :data:`NAV_SOLUTION` columns (plus estimated sensor states).
        name: short label, e.g. ``"eskf17"``, ``"spp"``, ``"reference"``.
        config: the configuration that produced it, echoed into every output.
        point: the point the solution describes (:class:`SolutionPoint`); None: taken
            from ``config["point"]`` when a reader stored it there, else the body point.
    """

    table: pd.DataFrame
    name: str = "solution"
    config: Mapping[str, Any] = field(default_factory=dict)
    point: SolutionPoint | None = None

    def __post_init__(self) -> None:
        require_columns(self.table, NAV_SOLUTION, self.name)
        if self.point is None:
            kind = self.config.get("point", "body") if isinstance(self.config, Mapping) else "body"
            object.__setattr__(self, "point", SolutionPoint(
                kind if kind in POINT_KINDS else "body"))

    def __len__(self) -> int:
        return len(self.table)

    def r_eb_e(self) -> np.ndarray:
        """(N, 3) ECEF positions of the solution's point (body or antenna), m."""
        t = self.table
        return np.asarray(ecef_from_lla(t["lat_rad"].to_numpy(), t["lon_rad"].to_numpy(),
                                        t["h_m"].to_numpy())).reshape(-1, 3)


# --- laser scans ----------------------------------------------------------------


@dataclass(frozen=True)
class LaserScans:
    """Planar laser range scans, all with the same beam layout.

    Attributes:
        t_gps_s: (N,) scan times, GPS time.
        angles_rad: (M,) beam angles, the ROS ``LaserScan`` convention: from the
            laser's forward axis x_l, positive to the left (counter-clockwise seen from
            above).  With l = (x forward, y right, z down) a beam at angle α points
            along ``[cos α, -sin α, 0]`` in l.
        ranges_m: (N, M) ranges; NaN where there was no return.
        max_range_m: the sensor's maximum range.
        range_sigma_m: 1σ range noise from the datasheet (NaN unknown).
        poses: optional (N, 3) planar poses ``x_m, y_m, yaw_rad`` logged with the
            scans (e.g. CARMEN), or None.
    """

    t_gps_s: np.ndarray
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    max_range_m: float
    range_sigma_m: float = float("nan")
    poses: np.ndarray | None = None

    def __post_init__(self) -> None:
        n, m = len(self.t_gps_s), len(self.angles_rad)
        if self.ranges_m.shape != (n, m):
            raise SchemaError(
                f"laser scans: ranges_m has shape {self.ranges_m.shape}, expected ({n}, {m})"
            )
        if self.poses is not None and self.poses.shape != (n, 3):
            raise SchemaError(f"laser scans: poses has shape {self.poses.shape}, expected ({n}, 3)")

    def __len__(self) -> int:
        return len(self.t_gps_s)


# --- metadata and the log ---------------------------------------------------------


@dataclass(frozen=True)
class Metadata:
    """What is known about the installation and the files.

    Attributes:
        lever_arm_ba_b_m: (3,) IMU-to-antenna lever arm l_ba_b, body frame, or None.
        C_br: (3, 3) rotation from the reference IMU frame r to the body frame b
            (boresight), or None when unknown.
        lever_arm_bl_b_m: (3,) IMU-to-laser lever arm, or None.
        C_bl: (3, 3) rotation from the laser frame to the body frame, or None.
        approx_r_e_m: (3,) approximate antenna position r_ea_e (e.g. a RINEX header), or None.
        marker: station / vehicle name.
        receiver: receiver type string.
        sensor_specs: datasheet figures by name (e.g. ``gyro_noise_rps_rthz``).
        sources: the files that were read.
        extra: anything else a reader found worth keeping (header fields, ...).
    """

    lever_arm_ba_b_m: tuple[float, float, float] | None = None
    C_br: tuple[tuple[float, ...], ...] | None = None
    lever_arm_bl_b_m: tuple[float, float, float] | None = None
    C_bl: tuple[tuple[float, ...], ...] | None = None
    approx_r_e_m: tuple[float, float, float] | None = None
    marker: str = ""
    receiver: str = ""
    sensor_specs: Mapping[str, float] = field(default_factory=dict)
    sources: tuple[str, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FlightLog:
    """Everything read from one flight's files, on the GPS time base.

    Each table is None when the log does not hold that channel.  ``ephemeris`` and
    ``glonass_ephemeris`` hold broadcast navigation records; ``iono`` holds broadcast
    ionosphere coefficients by name (``gps_alpha``, ``gps_beta``: 4 each, Klobuchar;
    ``gal_ai``: 3, NeQuick; ``bds_alpha``/``bds_beta``).
    """

    imu: pd.DataFrame | None = None
    gnss_obs: pd.DataFrame | None = None
    gnss_epochs: pd.DataFrame | None = None
    ephemeris: pd.DataFrame | None = None
    glonass_ephemeris: pd.DataFrame | None = None
    iono: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    receiver_pvt: pd.DataFrame | None = None
    laser: LaserScans | None = None
    baro: pd.DataFrame | None = None
    airspeed: pd.DataFrame | None = None
    odometry: pd.DataFrame | None = None
    reference: NavSolution | None = None
    meta: Metadata = field(default_factory=Metadata)

    def __post_init__(self) -> None:
        for name, schema in _TABLE_SCHEMAS.items():
            df = getattr(self, name)
            if df is not None:
                require_columns(df, schema, name)

    def channels(self) -> list[str]:
        """Names of the channels this log holds."""
        out = [n for n in _TABLE_SCHEMAS if getattr(self, n) is not None]
        if self.laser is not None:
            out.append("laser")
        if self.reference is not None:
            out.append("reference")
        return out

    def replace(self, **changes: Any) -> FlightLog:
        """A copy with some fields replaced."""
        return dataclasses.replace(self, **changes)


_TABLE_SCHEMAS: dict[str, Schema] = {
    "imu": IMU,
    "gnss_obs": GNSS_OBS,
    "gnss_epochs": EPOCHS,
    "ephemeris": EPHEMERIS,
    "glonass_ephemeris": GLONASS_EPHEMERIS,
    "receiver_pvt": RECEIVER_PVT,
    "baro": BARO,
    "airspeed": AIRSPEED,
    "odometry": ODOMETRY,
}


RECEIVER_DISTANCE_M = 100e3
"""Approximate positions of two observation files further apart than this are two
receivers (a moving receiver's files of one flight lie closer)."""


def receiver_identity(log: FlightLog) -> dict[str, Any]:
    """What identifies the receiver of ``log``'s GNSS observations: the non-empty ones of
    ``marker``, ``receiver``, ``antenna`` (``meta.extra``) and ``approx_r_e_m``."""
    m = log.meta
    out: dict[str, Any] = {}
    for key, value in (("marker", m.marker), ("receiver", m.receiver),
                       ("antenna", m.extra.get("antenna", ""))):
        if isinstance(value, str) and value.strip():
            out[key] = value.strip()
    if m.approx_r_e_m is not None and np.any(np.asarray(m.approx_r_e_m) != 0):
        out["approx_r_e_m"] = tuple(float(v) for v in m.approx_r_e_m)
    return out


def _receiver_difference(a: Mapping[str, Any], b: Mapping[str, Any]) -> str | None:
    for key in ("marker", "receiver", "antenna"):
        if key in a and key in b and a[key].upper() != b[key].upper():
            return f"{key} {a[key]!r} vs {b[key]!r}"
    if "approx_r_e_m" in a and "approx_r_e_m" in b:
        d = float(np.linalg.norm(np.subtract(a["approx_r_e_m"], b["approx_r_e_m"])))
        if d > RECEIVER_DISTANCE_M:
            return f"approximate positions {d / 1e3:.0f} km apart"
    return None


def check_same_receiver(logs: Iterable[FlightLog]) -> None:
    """Raise :class:`DataError` when the logs holding GNSS observations come from
    different receivers (marker, receiver type, antenna type differ, or approximate
    positions more than :data:`RECEIVER_DISTANCE_M` apart; fields a file leaves empty
    are not compared)."""
    with_obs = [lg for lg in logs if lg.gnss_obs is not None]
    for i, a in enumerate(with_obs):
        ida = receiver_identity(a)
        for b in with_obs[i + 1:]:
            diff = _receiver_difference(ida, receiver_identity(b))
            if diff:
                name_a = ", ".join(a.meta.sources) or "one log"
                name_b = ", ".join(b.meta.sources) or "another log"
                raise DataError(
                    f"{name_a} and {name_b} hold observations of different receivers "
                    f"({diff}); process each receiver on its own, or give "
                    "--mixed-receivers if they really are one receiver")


def merge_logs(logs: Iterable[FlightLog], *, mixed_receivers: bool = False) -> FlightLog:
    """Combine logs read from several files of one flight into one.

    Tables of the same channel are concatenated and sorted by time; metadata fields
    are taken from the first log that sets them; sources and the readers' warnings
    (``meta.extra["warnings"]``, one line each) are joined.

    Args:
        logs: the logs.
        mixed_receivers: allow GNSS observations of different receivers (see
            :func:`check_same_receiver`), which are refused otherwise.
    Raises:
        DataError: observations of different receivers without ``mixed_receivers``.
    """
    logs = list(logs)
    if not logs:
        return FlightLog()
    if not mixed_receivers:
        check_same_receiver(logs)
    fields: dict[str, Any] = {}
    for name in _TABLE_SCHEMAS:
        parts = [getattr(lg, name) for lg in logs if getattr(lg, name) is not None]
        if parts:
            df = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
            key = "t_gps_s" if "t_gps_s" in df.columns else "t_toc_s"
            fields[name] = df.sort_values(key, kind="stable").reset_index(drop=True)
    iono: dict[str, tuple[float, ...]] = {}
    for lg in logs:
        for k, v in lg.iono.items():
            iono.setdefault(k, v)
    fields["iono"] = iono
    for name in ("laser", "reference"):
        for lg in logs:
            if getattr(lg, name) is not None:
                fields[name] = getattr(lg, name)
                break
    meta_fields: dict[str, Any] = {}
    for f in dataclasses.fields(Metadata):
        if f.name == "sources":
            continue
        for lg in logs:
            v = getattr(lg.meta, f.name)
            if v not in (None, "", {}, ()):
                meta_fields[f.name] = v
                break
    meta_fields["sources"] = tuple(s for lg in logs for s in lg.meta.sources)
    warnings = [w for lg in logs for w in lg.meta.extra.get("warnings", ())]
    if warnings:  # every file's warnings, not only the first file's
        meta_fields["extra"] = {**meta_fields.get("extra", {}), "warnings": warnings}
    fields["meta"] = Metadata(**meta_fields)
    return FlightLog(**fields)
