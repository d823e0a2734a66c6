"""merge_logs refuses observations of different receivers unless asked to mix them."""

from __future__ import annotations

import numpy as np
import pytest

from mavpost.errors import DataError
from mavpost.log import FlightLog, Metadata, merge_logs, receiver_identity
from tests.unit.formats.sample_logs import T0, gnss_obs

NYA1 = (1202434.1303, 252632.2212, 6237772.4351)


def obs_log(name: str, t0: float, **meta: object) -> FlightLog:
    extra = {"antenna": meta.pop("antenna")} if "antenna" in meta else {}
    obs = gnss_obs(t0 + np.arange(3.0), np.random.default_rng(1))
    return FlightLog(gnss_obs=obs, meta=Metadata(sources=(name,), extra=extra, **meta))


def test_files_of_one_receiver_merge() -> None:
    a = obs_log("a.obs", T0, marker="NYA1", receiver="TRIMBLE NETR9", antenna="TRM59800.00",
                approx_r_e_m=NYA1)
    shifted = (NYA1[0] + 5e3, NYA1[1], NYA1[2])  # a moving receiver's next file
    b = obs_log("b.obs", T0 + 3, marker="nya1", receiver="TRIMBLE NETR9", approx_r_e_m=shifted)
    log = merge_logs([a, b])
    assert log.gnss_obs is not None and len(log.gnss_obs) == len(a.gnss_obs) + len(b.gnss_obs)
    assert log.meta.sources == ("a.obs", "b.obs")


@pytest.mark.parametrize("other, what", [
    ({"marker": "MAVPOST-SIM"}, "marker 'NYA1' vs 'MAVPOST-SIM'"),
    ({"receiver": "MAVPOST SIM L1"}, "receiver 'TRIMBLE NETR9' vs 'MAVPOST SIM L1'"),
    ({"antenna": "MAVPOST SIM PATCH"}, "antenna"),
    ({"approx_r_e_m": (3800000.0, 700000.0, 5000000.0)}, "km apart"),
])
def test_observations_of_different_receivers_are_refused(other: dict, what: str) -> None:
    a = obs_log("nya1.crx", T0, marker="NYA1", receiver="TRIMBLE NETR9", antenna="TRM59800.00",
                approx_r_e_m=NYA1)
    b = obs_log("flight.obs", T0, **other)
    with pytest.raises(DataError, match="different receivers") as err:
        merge_logs([a, b])
    msg = str(err.value)
    assert what in msg and "nya1.crx" in msg and "flight.obs" in msg
    assert "--mixed-receivers" in msg
    mixed = merge_logs([a, b], mixed_receivers=True)
    assert mixed.gnss_obs is not None


def test_logs_without_observations_are_not_compared() -> None:
    a = obs_log("a.obs", T0, marker="NYA1", approx_r_e_m=NYA1)
    imu_only = FlightLog(meta=Metadata(marker="uav-7", receiver="px4", sources=("f.mcap",)))
    assert merge_logs([a, imu_only]).meta.marker == "NYA1"


def test_identity_leaves_out_empty_fields() -> None:
    lg = obs_log("x", T0, marker=" ", approx_r_e_m=(0.0, 0.0, 0.0))
    assert receiver_identity(lg) == {}
