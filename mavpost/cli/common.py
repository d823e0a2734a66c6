"""Helpers shared by the command modules: messages for commands not in this version, the
``--progress`` option and the progress display on stderr."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import click

from mavpost.errors import ConfigError

F = TypeVar("F", bound=Callable[..., Any])


def progress_option(func: F) -> F:
    """The ``--progress/--no-progress`` option (default: shown when stderr is a terminal)."""
    return click.option("--progress/--no-progress", default=None,
                        help="Show progress on stderr (default: when stderr is a "
                             "terminal).")(func)


class Progress:
    """What a long command is doing, on stderr: a bar over its steps with the time spent.

    Disabled (silent) unless ``enabled``; ``None`` means "when stderr is a terminal", so
    pipes and files never see it and stdout stays clean.  The elapsed time ticks once a
    second while a step runs (a step may be one long library call).
    """

    def __init__(self, desc: str, total: int, enabled: bool | None = None) -> None:
        self._bar: Any = None
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        if enabled is None:
            enabled = sys.stderr.isatty()
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=True,
                             bar_format="{desc}: {n}/{total} |{bar:12}|{postfix} [{elapsed}]")
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    @property
    def enabled(self) -> bool:
        """True when the progress is shown."""
        return self._bar is not None

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            self._bar.refresh()

    @contextmanager
    def step(self, text: str) -> Iterator[None]:
        """Show ``text`` as the current step; count it done when the block ends."""
        if self._bar is not None:
            self._bar.set_postfix_str(text)
        yield
        if self._bar is not None:
            self._bar.update(1)

    def note(self, text: str) -> None:
        """A line on stderr above the bar (only when the progress is shown)."""
        if self._bar is not None:
            self._bar.write(text, file=sys.stderr)

    def close(self) -> None:
        """Stop the ticker and close the bar."""
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
        if self._bar is not None:
            self._bar.set_postfix_str("done")
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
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
    out: dict[str, Any] = {}
    if imu_mapping or imu_axes or imu_mount_rpy:
        from mavpost.formats.imu_csv import DEFAULT_MAPPING, load_mapping, with_mounting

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
