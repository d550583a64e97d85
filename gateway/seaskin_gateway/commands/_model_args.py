"""The model options ``run`` and ``replay`` share."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--model", type=Path,
                   help="one model (folder or model.onnx) for every finger (overrides [model])")
    g.add_argument("--models", type=Path, metavar="DIR",
                   help="a folder of model folders: each finger gets the model whose card "
                        "names its skin's serial (overrides [model])")
