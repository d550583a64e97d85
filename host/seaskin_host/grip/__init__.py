"""Grip intelligence on the host: the slip detector's evaluation (``seaskin-host grip
evaluate``) against simulated ground truth, beside the fixed-μ friction cone."""
