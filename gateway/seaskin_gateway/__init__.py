"""seaskin gateway: the ROV side. CAN skin frames in, grip wrenches out.

Importing this package is cheap: heavy modules (onnxruntime, zenoh, pymavlink) are
imported only by the modules that use them, and torch never.
"""

__version__ = "0.1.0"
