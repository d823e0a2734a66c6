"""Sensor fusion: the tightly-coupled GNSS/INS error-state Kalman filter and its parts.

Modules: :mod:`~mavpost.fusion.states` (error-state layout and sign convention),
:mod:`~mavpost.fusion.errormodel` (linearised NED error dynamics, compiled
propagation), :mod:`~mavpost.fusion.kalman` (sequential scalar Joseph update),
:mod:`~mavpost.fusion.config` (noise figures from a datasheet),
:mod:`~mavpost.fusion.measurements` (GNSS measurement rows on the error state),
:mod:`~mavpost.fusion.filter` (:func:`run_filter`).
"""
