"""Calibration datasets: building them from testbed logs, storing and loading them."""
