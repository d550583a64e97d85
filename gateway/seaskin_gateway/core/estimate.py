"""The force-torque estimator: an onnxruntime session checked against its model card.

``Estimator.load(path, skins)`` refuses to run a model unless (in this order) the card
is present and readable, the model file's sha256 matches the card, the card's taxel
order and image cells equal every finger's skin, its input units are volts and its
output is ``[fx, fy, fz, tz]`` in ``[N, N, N, N*m]``, the ONNX file loads, its input and
output names and shapes equal the card's, and a trial batch comes out ``[batch, 4]``.
Every failure is a :class:`ModelError` saying what to do. onnxruntime is imported here
only (never torch).

``run(images)`` takes tactile images ``[N, 1, H, W]`` (any N: batches across fingers and
samples, split into ``batch``-sized calls) and returns wrenches ``[N, 4]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import ModelError
from .modelcard import OUTPUT_AXES, OUTPUT_UNITS, ModelCard, load_card
from .types import SkinGeometry


@dataclass
class Estimator:
    card: ModelCard
    model_path: Path
    session: Any
    batch: int = 256

    @staticmethod
    def load(path: str | Path, skins: Sequence[SkinGeometry], *, threads: int = 1,
             batch: int = 256, verify: bool = True) -> Estimator:
        model_path, card = load_card(path, verify=verify)
        for skin in skins:
            card.check_geometry(skin, f"{model_path.parent / 'card.json'}")
        if tuple(card.output_axes) != OUTPUT_AXES or tuple(card.output_units) != OUTPUT_UNITS:
            raise ModelError(f"{model_path}: the card says the output is "
                             f"{list(card.output_axes)} in {list(card.output_units)}; the "
                             f"gateway needs {list(OUTPUT_AXES)} in {list(OUTPUT_UNITS)}")
        session = _session(model_path, threads)
        est = Estimator(card, model_path, session, batch)
        est._check_io()
        return est

    @property
    def sha256(self) -> str:
        return self.card.sha256

    def _check_io(self) -> None:
        where = str(self.model_path)
        inputs = self.session.get_inputs()
        outputs = self.session.get_outputs()
        if len(inputs) != 1 or inputs[0].name != self.card.input_name:
            raise ModelError(f"{where}: the model's inputs are {[i.name for i in inputs]}, "
                             f"its card says one input {self.card.input_name!r}")
        shape = list(inputs[0].shape)
        want = list(self.card.input_shape)
        if len(shape) != len(want) or any(isinstance(a, int) and isinstance(b, int) and a != b
                                          for a, b in zip(shape, want, strict=True)):
            raise ModelError(f"{where}: input shape {shape} does not match the card's {want}")
        if not any(o.name == self.card.output_name for o in outputs):
            raise ModelError(f"{where}: no output {self.card.output_name!r} (the model has "
                             f"{[o.name for o in outputs]})")
        trial = np.zeros((2, *[int(d or 1) for d in want[1:]]), np.float32)
        try:
            out = self._run(trial)
        except Exception as exc:
            raise ModelError(f"{where}: the model fails on a trial batch: {exc}") from None
        if out.shape != (2, len(OUTPUT_AXES)):
            raise ModelError(f"{where}: output shape {list(out.shape)} for a batch of 2, "
                             f"expected [2, {len(OUTPUT_AXES)}]")

    def _run(self, images: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        return np.asarray(self.session.run([self.card.output_name],
                                           {self.card.input_name: images})[0])

    def run(self, images: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        n = images.shape[0]
        if n == 0:
            return np.zeros((0, 4))
        x = np.ascontiguousarray(images, dtype=np.float32)
        if n <= self.batch:
            return self._run(x).astype(np.float64)
        return np.concatenate([self._run(x[i:i + self.batch])
                               for i in range(0, n, self.batch)]).astype(np.float64)


def _session(model_path: Path, threads: int) -> Any:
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
