"""GNSS: broadcast ephemerides → satellite states, atmosphere, the measurement layer, SPP.

The measurement layer every estimator shares: :mod:`~mavpost.gnss.config`
(:class:`GnssModelConfig`), :mod:`~mavpost.gnss.obsindex` (integer epoch, satellite,
signal, track and interval ids), :mod:`~mavpost.gnss.corrected` (the corrected-observation
table with per-epoch slices), :mod:`~mavpost.gnss.models` (per-epoch pseudorange, Doppler
and TDCP models: predicted observation, H, R) and :mod:`~mavpost.gnss.windup` (carrier
phase wind-up).

Modules: :mod:`~mavpost.gnss.ephemeris` (selection, satellite position/velocity/clock,
light time and Earth rotation, group delays), :mod:`~mavpost.gnss.atmosphere`
(Klobuchar, Saastamoinen + Niell), :mod:`~mavpost.gnss.weights` (σ models),
:mod:`~mavpost.gnss.spp` (single-point positioning with RAIM),
:mod:`~mavpost.gnss.tdcp` (velocity from time-differenced carrier phase and from
Doppler), :mod:`~mavpost.gnss.slips` (cycle-slip and receiver clock-jump detection) and
:mod:`~mavpost.gnss.pipeline` (GNSS-only :class:`~mavpost.log.NavSolution`).
"""

from mavpost.gnss.atmosphere import klobuchar_delay, saastamoinen_delay
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import CorrectedObs, corrected_observations
from mavpost.gnss.ephemeris import (
    SatStates,
    geometric_range,
    group_delay_s,
    sat_pos_vel_clk,
    satellite_states,
    select_ephemeris,
    transmit_states,
)
from mavpost.gnss.obsindex import ObservationIndex, observation_index
from mavpost.gnss.spp import SppConfig, SppFlag, SppResult, spp, spp_log

__all__ = [
    "CorrectedObs",
    "GnssModelConfig",
    "ObservationIndex",
    "SatStates",
    "SppConfig",
    "SppFlag",
    "SppResult",
    "corrected_observations",
    "geometric_range",
    "group_delay_s",
    "klobuchar_delay",
    "observation_index",
    "saastamoinen_delay",
    "sat_pos_vel_clk",
    "satellite_states",
    "select_ephemeris",
    "spp",
    "spp_log",
    "transmit_states",
]
