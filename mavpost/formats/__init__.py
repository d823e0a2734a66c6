"""Readers and writers of log files, one module a format.

Open files through the registry (:mod:`mavpost.formats.registry`), which tells a
format by its content: :func:`open_log` for the files of one flight merged into a
:class:`~mavpost.log.FlightLog`, :func:`open_file` for one file with its solutions and
header facts, :func:`sniff` for the format name.  Format modules (``mcap``, ``rinex``,
``ubx``, ``solution_csv``, ``ulog``, ``dataflash``, ``rosbag``, ``novatel``, ``imu_csv``,
...) never import each other; they share only the helpers ``_io`` (decompression),
``navmsg`` (broadcast navigation-message decoding, for any raw receiver format),
``notes`` (the warning channel: ``meta.extra["warnings"]``, one line each, and captured
library chatter), ``timefit`` (mapping a logger's clock onto GPS time) and
``signatures`` (naming a recognised format in an unknown-format error), ``csvtext``
(compiled text of numeric tables: CSV lines and JSON rows, floats exact), and
:mod:`mavpost.fileio` (atomic writes, JSON values) with the rest of the package.

The readers of logs with many message types (UBX, ULog, DataFlash, ROS bags, NovAtel)
also describe what they found in ``meta.extra["contents"]``: ``found``
(message types or topics with counts), ``used`` (channel → source) and ``not_used``
(with the reason), which ``mavpost inspect`` prints.
"""

from mavpost.formats.registry import READERS, Reader, open_file, open_log, register, sniff

__all__ = ["READERS", "Reader", "open_file", "open_log", "register", "sniff"]
