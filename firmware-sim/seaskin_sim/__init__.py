"""seaskin firmware simulator: a physical model of the skin and the MCU that frames it."""

__version__ = "0.1.0"
