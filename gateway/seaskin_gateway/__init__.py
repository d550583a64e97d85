"""seaskin gateway: the ROV side. CAN skin frames in, grip wrenches out.

Importing this package is cheap: heavy modules (onnxruntime, zenoh, pymavlink) are
imported only by the modules that use them, and torch never. It installs the file
reader behind the pure core's ``load_icd`` (:mod:`seaskin_gateway.dbc_file`).
"""

__version__ = "0.1.0"

from .core.icd import use_icd_loader as _use_icd_loader
from .dbc_file import load_dbc as _load_dbc

_use_icd_loader(_load_dbc)
