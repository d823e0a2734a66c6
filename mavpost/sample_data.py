"""Where the bundled sample flight lives.

The sample flight (``sample_data/`` at the top of the source tree, see its README) is
the embedded default every user meets first.  It is found in the source checkout (an
editable install), else where ``pip install`` puts it (``<prefix>/share/mavpost/
sample_data``); ``MAVPOST_SAMPLE_DATA`` overrides the place.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from mavpost.errors import DataError

SAMPLE_NAV = "flight.nav"
"""The GPS broadcast navigation file of the sample flight: the records of the real
IGS NYA1 2024-05-03 file that the simulated satellites fly."""


def sample_data_dir(required: bool = True) -> Path:
    """The sample-flight folder.

    Raises:
        DataError: ``required`` and the folder is not there (an installation from a
            wheel without the source tree).
    """
    env = os.environ.get("MAVPOST_SAMPLE_DATA")
    places = [Path(env)] if env else [Path(__file__).resolve().parents[1] / "sample_data",
                                      Path(sys.prefix) / "share" / "mavpost" / "sample_data"]
    p = next((q for q in places if (q / "flight.mcap").is_file()), places[0])
    if required and not (p / "flight.mcap").is_file():
        raise DataError(
            f"the bundled sample flight is not at {' nor '.join(str(q) for q in places)}: "
            "install mavpost from its source checkout (pip install .), set "
            "MAVPOST_SAMPLE_DATA to the sample_data folder, or make one with 'mavpost "
            "simulate flight OUTDIR'")
    return p
