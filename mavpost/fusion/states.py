"""The error state of the navigation filter: layout, names and the sign convention.

Every error is **truth minus estimate** (δx = x_true − x̂), and the filter is closed
loop: after each GNSS epoch the estimated errors are fed back into the strapdown
solution and the sensor-error estimates, and the error estimate is reset to zero.

Slices (17 states, the paper's Eq. 1, plus the 3 gyro drift states of the 20-state
filter):

======  =====  =======================================================================
name    unit   meaning
======  =====  =======================================================================
POS     m      δr_n: position error of the IMU point, north/east/down metres:
               (R_N + h) δlat, (R_E + h) cos(lat) δlon, −δh (radii of the estimate)
VEL     m/s    δv_eb_n = v_true − v̂, each resolved in its own NED frame
ATT     rad    δψ, the attitude error resolved in NED: ``C_nb,true = exp([δψ×]) Ĉ_nb``
               (the project convention, :func:`mavpost.geo.rotations.attitude_error`)
BG      rad/s  gyro bias error δb_g (the gyro measures ω̃ = ω + b_g + noise)
BA      m/s²   accelerometer bias error δb_a (f̃ = f + b_a + noise)
CLK     m      receiver clock error × c
DRIFT   m/s    receiver clock drift × c
GDRIFT  rad/s² gyro bias rate (drift) ḃ_g, 20-state filter only
======  =====  =======================================================================

The GNSS measurement models of the TDCP updates also need the position, attitude and
clock errors of the previous epoch: these are carried as a *clone* (stochastic
cloning) appended after the filter states: CPOS (3), CATT (3), CCLK (1).
"""

from __future__ import annotations

from dataclasses import dataclass

POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
BG = slice(9, 12)
BA = slice(12, 15)
CLK = 15
DRIFT = 16
GDRIFT = slice(17, 20)

N_CLONE = 7
"""Clone of (POS, ATT, CLK) of the previous epoch, appended after the filter states."""


@dataclass(frozen=True)
class StateLayout:
    """Sizes and offsets of one filter variant's error state.

    Attributes:
        n: filter states (17 or 20; 11 for the GNSS-only PVA filter is not this class).
        gyro_drift: True when the GDRIFT states exist (20-state filter).
    """

    n: int

    def __post_init__(self) -> None:
        if self.n not in (17, 20):
            raise ValueError(f"the inertial filter has 17 or 20 states, not {self.n}")

    @property
    def gyro_drift(self) -> bool:
        """True for the 20-state filter."""
        return self.n == 20

    @property
    def n_aug(self) -> int:
        """Filter states plus the previous-epoch clone."""
        return self.n + N_CLONE

    @property
    def cpos(self) -> slice:
        """Clone of the previous epoch's POS error."""
        return slice(self.n, self.n + 3)

    @property
    def catt(self) -> slice:
        """Clone of the previous epoch's ATT error."""
        return slice(self.n + 3, self.n + 6)

    @property
    def cclk(self) -> int:
        """Clone of the previous epoch's CLK error."""
        return self.n + 6

    def names(self) -> list[str]:
        """One short name per filter state (for tables and messages)."""
        out = ["pos_n", "pos_e", "pos_d", "vel_n", "vel_e", "vel_d", "att_n", "att_e",
               "att_d", "bg_x", "bg_y", "bg_z", "ba_x", "ba_y", "ba_z", "clk", "drift"]
        if self.gyro_drift:
            out += ["gdrift_x", "gdrift_y", "gdrift_z"]
        return out
