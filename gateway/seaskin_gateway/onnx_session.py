"""The inference session: a model folder opened with onnxruntime, checked against its card.

``open_estimator(path, skins)`` refuses to run a model unless (in this order) the card
is present and readable, the model file's sha256 matches the card, the card's taxel
order and image cells equal every finger's skin, its input units are volts and its
output is ``[fx, fy, fz, tz]`` in ``[N, N, N, N*m]``, the ONNX file loads, its input and
output names and shapes equal the card's, and a trial batch comes out ``[batch, 4]``.
Every failure is a :class:`ModelError` saying what to do. onnxruntime is imported here
only (never torch).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .core.errors import ModelError
from .core.estimate import Estimator, check_card
from .core.types import SkinGeometry
from .modelfiles import load_card


def open_estimator(path: str | Path, skins: Sequence[SkinGeometry], *, threads: int = 1,
                   batch: int = 256, verify: bool = True) -> Estimator:
    """The checked estimator of the model at ``path`` (a folder, or model.onnx beside
    its card)."""
    model_path, card = load_card(path, verify=verify)
    check_card(card, model_path, skins)
    return Estimator.from_session(card, model_path, open_session(model_path, threads),
                                  batch=batch)


def open_session(model_path: Path, threads: int = 1) -> Any:
    """An onnxruntime CPU session, sequential, ``threads`` intra-op threads."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(str(model_path), sess_options=opts,
                                    providers=["CPUExecutionProvider"])
    except Exception as exc:
        raise ModelError(f"{model_path}: not a loadable ONNX model ({exc.__class__.__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else 'no detail'}); "
                         "re-export it with `seaskin-host train`") from None
