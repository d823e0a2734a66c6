"""Fusion of IMU and GNSS: estimators that turn a :class:`~mavpost.log.FlightLog` into a
:class:`~mavpost.log.NavSolution` (the factor-graph smoother in :mod:`mavpost.fusion.smoother`)."""
