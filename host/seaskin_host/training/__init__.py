"""Training force-torque models on calibration datasets: split, fit, export, score."""
