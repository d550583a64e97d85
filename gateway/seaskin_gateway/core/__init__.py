"""The pure core shared by the gateway, the simulator and the host tools.

No I/O happens here: values, the CAN interface (DBC) codec, configuration parsing,
skin geometry and the feature code that turns counts into tactile images.
"""
