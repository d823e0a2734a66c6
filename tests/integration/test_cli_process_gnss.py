"""``mavpost process log --filter gnss`` (no IMU) on a simulated variant of the sample
flight's first minutes with 50 m pseudorange outliers on a third of the satellites of
every epoch: epoch-wise SPP gives wild positions or none, the filter a sound one at
every epoch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.mcap import write_mcap
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.fusion.config import load_config
from mavpost.fusion.gnss_input import model_config
from mavpost.geo.frames import ecef_from_lla
from mavpost.gnss.spp import SppConfig, spp_log
from tests.flights import horizontal_errors, sample_flight_cut

T_END_S = 180.0
OUTLIER_M = 50.0


def test_gnss_filter_with_outliers_on_a_third_of_the_satellites(tmp_path: Path) -> None:
    cut, truth = sample_flight_cut(T_END_S, imu=False)
    obs = cut.gnss_obs.copy()
    rng = np.random.default_rng(7)
    bad = np.zeros(len(obs), dtype=bool)
    for _, rows in obs.groupby("t_gps_s").indices.items():
        sats = obs["sat"].to_numpy()[rows]
        u = np.unique(sats)
        bad[rows[np.isin(sats, rng.choice(u, size=u.size // 3, replace=False))]] = True
    obs.loc[bad, "pr_m"] += OUTLIER_M
    cut = cut.replace(gnss_obs=obs)
    # the premise: epoch-wise SPP (with its fault exclusion) is wild or absent
    spp = spp_log(cut, SppConfig(model=model_config(load_config("gnss", cut.meta.sensor_specs))))
    e_spp = horizontal_errors(spp.t_gps_s, spp.r_e_m, None, truth)[0]
    n_ep = spp.t_gps_s.size
    assert np.nanmean(e_spp[np.isfinite(e_spp)] > 10.0) > 0.2 and np.nanmax(e_spp) > 50.0
    src = write_mcap(tmp_path / "cut.mcap", cut)
    out = tmp_path / "gnss.csv"
    res = CliRunner().invoke(cli, ["process", "log", str(src), "--filter", "gnss", "-o",
                                   str(out), "--no-progress"])
    assert res.exit_code == 0, res.stderr
    assert "gnss filter, no IMU, 11 states" in res.stdout
    tab = read_solution_csv(out).table
    assert len(tab) >= n_ep - 1  # a solution at every epoch from the first fix on
    r = np.asarray(ecef_from_lla(tab["lat_rad"], tab["lon_rad"], tab["h_m"])).reshape(-1, 3)
    e = horizontal_errors(tab["t_gps_s"].to_numpy(), r, None, truth)[0]
    assert tab["lat_rad"].notna().all()
    assert np.isfinite(e).sum() > 300  # the epochs on the truth's 10 Hz grid
    # the start is the first SPP fix, itself possibly dragged tens of metres by the
    # outliers (given 100 m σ): judged once the ranges have pulled it in (10 s)
    late = tab["t_gps_s"].to_numpy() - float(tab["t_gps_s"].iloc[0]) > 10.0
    assert np.nanmax(e[late]) < 10.0 and np.sqrt(np.nanmean(e[late] ** 2)) < 4.0
    m = pd.read_csv(tmp_path / "gnss.measurements.csv")
    pr = m[m["kind"] == "pr"]
    # most of the corrupted third is rejected, few of the clean ranges are
    key = pd.MultiIndex.from_arrays([obs["t_gps_s"].round(3), obs["sat"]])
    is_bad = pd.Series(bad, index=key)
    flag = is_bad.reindex(pd.MultiIndex.from_arrays([pr["t_gps_s"].round(3), pr["sat"]]))
    flag = flag.fillna(False).to_numpy(bool)
    after = (pr["t_gps_s"].to_numpy() - float(tab["t_gps_s"].iloc[0]) > 10.0)
    used = pr["used"].to_numpy(bool)
    assert (~used[flag & after]).mean() > 0.9
    assert used[~flag & after].mean() > 0.9
