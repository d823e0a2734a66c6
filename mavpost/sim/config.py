"""The simulator's whole configuration, :class:`SimConfig`, and its TOML loading.

Every datasheet figure of ``shared/design/sample-flight-spec.md`` is a field of one of
the section dataclasses below with the spec value as its default, so
``SimConfig()`` *is* the sample flight.  A TOML file overrides any subset::

    [gnss]
    code_sigma_zenith_m = 2.0
    [profile]
    tight_bank_deg = 45.0

Unknown keys or wrong types raise :class:`~mavpost.errors.ConfigError` naming the key
and the file.  The configuration is frozen, and echoed (:func:`config_to_dict`,
:func:`config_to_toml`) into the truth files of a simulation (``truth.json``,
``config.toml``); the log holds only the sensors' datasheet figures
(:data:`mavpost.sim.flight.LOG_SPECS`).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mavpost.errors import ConfigError
from mavpost.sim._config_io import as_dict, merge, to_toml
from mavpost.sim.clock import ClockConfig
from mavpost.sim.gnss_model import GnssConfig
from mavpost.sim.imu_model import ImuErrorConfig
from mavpost.sim.laser_model import LaserConfig
from mavpost.sim.profile import DEFAULT_START_GPS_S, ProfileConfig
from mavpost.sim.reference_model import ReferenceConfig
from mavpost.sim.world import WorldConfig

SAMPLE_START_GPS_S = DEFAULT_START_GPS_S
"""Start of the sample flight, GPS time (see :data:`~mavpost.sim.profile.DEFAULT_START_GPS_S`)."""


@dataclass(frozen=True)
class OutputConfig:
    """What is written besides the sensor data.

    Attributes:
        truth_rate_hz: rate of the truth trajectory in ``truth.npz`` (it must divide
            the profile's truth rate); the exact trajectory at the profile's rate is
            regenerated from the configuration (it involves no random numbers), so
            the file keeps a light copy to keep the sample flight small.
        imu_truth_rate_hz: rate of the IMU error states in ``truth.npz`` (must divide
            the IMU rate; the biases are slow processes).
        mcap_compression: chunk compression of ``flight.mcap``: ``"zstd"``, ``"lz4"``
            or ``"none"``.
        progress: show progress bars on the terminal.
    """

    truth_rate_hz: float = 10.0
    imu_truth_rate_hz: float = 10.0
    mcap_compression: str = "zstd"
    progress: bool = True


@dataclass(frozen=True)
class SimConfig:
    """Everything a simulated flight depends on besides the seed.

    Sections: ``profile`` (flight path, start time), ``imu`` (MEMS IMU errors),
    ``gnss`` (receiver, ephemeris file, masking), ``clock`` (receiver TCXO),
    ``reference`` (reference navigation system), ``world`` (obstacles), ``laser``
    (laser range finder), ``output``.
    """

    profile: ProfileConfig = field(default_factory=ProfileConfig)
    imu: ImuErrorConfig = field(default_factory=ImuErrorConfig)
    gnss: GnssConfig = field(default_factory=GnssConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def __post_init__(self) -> None:
        self.imu.validate()
        if self.output.mcap_compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"output.mcap_compression must be 'zstd', 'lz4' or 'none', "
                              f"not {self.output.mcap_compression!r}")


def config_from_dict(data: dict[str, Any], source: str = "") -> SimConfig:
    """The default :class:`SimConfig` with the nested mapping ``data`` applied.

    Raises:
        ConfigError: unknown key or wrong type (the message names the key and source).
    """
    return merge(SimConfig(), data, source)


def load_config(path: str | Path) -> SimConfig:
    """Read a TOML file of overrides (any subset of the sections) into a SimConfig.

    Raises:
        ConfigError: unreadable file, TOML syntax error (with line), unknown key or
            wrong type.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read the configuration file ({err})") from err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err
    return config_from_dict(data, str(p))


def config_to_dict(cfg: SimConfig) -> dict[str, Any]:
    """The configuration as a nested plain dict (lists for tuples; NaN kept)."""
    return as_dict(cfg)


def config_to_toml(cfg: SimConfig, header: str = "") -> str:
    """The full configuration as TOML text that :func:`load_config` reads back."""
    return to_toml(config_to_dict(cfg), header)
