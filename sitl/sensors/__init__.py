"""Simulated sensors, one module each, each with its own seeded generator (see :mod:`sitl.plant`)."""
