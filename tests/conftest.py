"""Fixtures shared by every test module: the simulated flights of tests/flights.py."""

from tests.flights import sample_flight, variant_flight  # noqa: F401
