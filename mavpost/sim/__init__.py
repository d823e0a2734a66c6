"""The simulator: the sample flight's truth trajectory, sensors, obstacle world and files.

* :mod:`~mavpost.sim.profile`, :mod:`~mavpost.sim.trajectory` — flight profile → truth
  :class:`~mavpost.sim.trajectory.Trajectory` (1 kHz).
* :mod:`~mavpost.sim.imu_model` — MEMS IMU errors and sampling.
* :mod:`~mavpost.sim.gnss_model`, :mod:`~mavpost.sim.clock` — GPS L1 C/A receiver on the
  real broadcast ephemeris (satellites flying orbits and clocks slightly off it), with
  its TCXO clock; :mod:`~mavpost.sim.windup` — carrier-phase wind-up.
* :mod:`~mavpost.sim.reference_model` — the reference navigation system (boresight).
* :mod:`~mavpost.sim.world`, :mod:`~mavpost.sim.laser_model` — obstacles and the 2-D
  laser range finder.
* :mod:`~mavpost.sim.config` — :class:`~mavpost.sim.config.SimConfig` (every spec figure,
  TOML overrides); :mod:`~mavpost.sim.flight` — :func:`~mavpost.sim.flight.simulate_flight`,
  the orchestrator that writes the files; :mod:`~mavpost.sim.start_time` — how the sample
  flight's start time was chosen.

Entry points: ``simulate_flight(SimConfig(), seed=1, outdir)`` (what
``mavpost simulate flight`` runs) and ``run_simulation`` (in memory).
"""

from mavpost.sim.config import SimConfig, config_from_dict, config_to_toml, load_config
from mavpost.sim.flight import FlightPaths, FlightResult, run_simulation, simulate_flight

__all__ = [
    "FlightPaths", "FlightResult", "SimConfig", "config_from_dict", "config_to_toml",
    "load_config", "run_simulation", "simulate_flight",
]
