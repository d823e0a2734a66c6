"""Measurement error models (1σ) and weights of GNSS code observations.

* Elevation model: σ² = a² + b² / sin²(el) — the common "a + b/sin el" variance form
  (RTKLIB, many receivers); a, b in metres.
* C/N0 model (SIGMA-ε, Hartinger & Brunner 1999): σ² = a² + C · 10^(−C/N0 / 10), with
  C in m²·Hz; C = 1.61e4 m²Hz for GPS C/A code by default (σ ≈ 0.7 m at 45 dB-Hz).
* The total σ of an observation (these terms plus the broadcast orbit/clock error and
  the independent parts of the atmosphere corrections) is the measurement layer's:
  :func:`mavpost.gnss.corrected.code_sigma_m` with the
  :class:`~mavpost.gnss.config.GnssModelConfig` coefficients.

Weights are 1/σ² (1/m²).  All arguments broadcast; angles in radians.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

MIN_SIN_EL = np.sin(np.deg2rad(1.0))
"""sin(el) is clipped to this from below, so a satellite at the horizon gets a finite σ."""


def elevation_sigma_m(elev_rad: npt.ArrayLike, a_m: float = 0.3,
                      b_m: npt.ArrayLike = 0.3) -> FloatArray:
    """1σ of the elevation model, sqrt(a² + b² / sin²(el)), in the unit of a and b
    (m for code and phase, m/s for Doppler); ``b_m`` may be an array (broadcast)."""
    s = np.maximum(np.sin(np.asarray(elev_rad, dtype=np.float64)), MIN_SIN_EL)
    b = np.asarray(b_m, dtype=np.float64)
    return np.asarray(np.sqrt(a_m * a_m + (b / s) ** 2))


def elevation_weight(elev_rad: npt.ArrayLike, a_m: float = 0.3, b_m: float = 0.3) -> FloatArray:
    """Weight 1/σ² (1/m²) of the elevation model."""
    return np.asarray(1.0 / elevation_sigma_m(elev_rad, a_m, b_m) ** 2)


def cn0_sigma_m(cn0_dbhz: npt.ArrayLike, a_m: float = 0.0, c_m2hz: float = 1.61e4) -> FloatArray:
    """1σ code error of the C/N0 (SIGMA-ε) model, m: sqrt(a² + C 10^(−C/N0/10)).

    NaN C/N0 gives NaN (callers fall back to the elevation model).
    """
    c = np.asarray(cn0_dbhz, dtype=np.float64)
    return np.asarray(np.sqrt(a_m * a_m + c_m2hz * 10.0 ** (-c / 10.0)))


def cn0_weight(cn0_dbhz: npt.ArrayLike, a_m: float = 0.0, c_m2hz: float = 1.61e4) -> FloatArray:
    """Weight 1/σ² (1/m²) of the C/N0 model."""
    return np.asarray(1.0 / cn0_sigma_m(cn0_dbhz, a_m, c_m2hz) ** 2)
