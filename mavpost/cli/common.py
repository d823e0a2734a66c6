"""Helpers shared by the command modules."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

from mavpost.errors import ConfigError, NotBuiltError


def not_built(what: str) -> NotBuiltError:
    """The error of a command whose implementation is not in this version yet."""
    return NotBuiltError(f"{what} is not available in this version of mavpost yet; "
                         "no result was written")


def reader_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Add the options that tell readers what a file's content does not (IMU CSV column
    mapping and mounting, ROS topics); the command gets ``imu_mapping``, ``imu_axes``,
    ``imu_mount_rpy`` and ``topics`` for :func:`reader_options_from`."""
    opts = [
        click.option("--imu-mapping", "imu_mapping", type=click.Path(exists=True, dir_okay=False),
                     help="TOML file with the column mapping of IMU CSV files "
                          "(columns, units, time, mounting; see the README)."),
        click.option("--imu-axes", "imu_axes", metavar="AX,AY,AZ",
                     help="IMU CSV mounting as the signed sensor axes along body x (forward), "
                          "y (right), z (down), e.g. -y,-x,-z."),
        click.option("--imu-mount-rpy", "imu_mount_rpy", metavar="R,P,Y",
                     help="IMU CSV mounting as roll,pitch,yaw in degrees of the sensor axes "
                          "relative to the body axes, e.g. 180,0,-90."),
        click.option("--topic", "topics", multiple=True, metavar="KIND=TOPIC",
                     help="ROS bag topic to use for a kind (imu, gnss, laser, odometry) "
                          "instead of the first topic of the matching type; repeatable."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def reader_options_from(imu_mapping: str | None, imu_axes: str | None,
                        imu_mount_rpy: str | None, topics: tuple[str, ...]) -> dict[str, Any]:
    """The registry's reader options (``open_log(..., options=)``) from the CLI values."""
    from mavpost.formats.imu_csv import DEFAULT_MAPPING, load_mapping, with_mounting

    out: dict[str, Any] = {}
    if imu_mapping or imu_axes or imu_mount_rpy:
        if imu_axes and imu_mount_rpy:
            raise ConfigError("give --imu-axes or --imu-mount-rpy, not both")
        mapping = load_mapping(imu_mapping) if imu_mapping else DEFAULT_MAPPING
        if imu_axes or imu_mount_rpy:
            mapping = with_mounting(mapping, axes=imu_axes, rpy_deg=imu_mount_rpy)
        out["imu_csv"] = {"mapping": mapping}
    if topics:
        sel: dict[str, str] = {}
        for item in topics:
            kind, sep, topic = item.partition("=")
            if not sep or not topic.strip():
                raise ConfigError(f"--topic {item!r}: write KIND=TOPIC, e.g. imu=/imu/data")
            sel[kind.strip()] = topic.strip()
        out["rosbag"] = {"topics": sel}
    return out


def echo_warnings(log: Any) -> None:
    """Print the readers' warnings of a log (``meta.extra["warnings"]``) to stderr, one line
    each."""
    for w in log.meta.extra.get("warnings", ()):
        click.echo(f"mavpost: warning: {w}", err=True)
