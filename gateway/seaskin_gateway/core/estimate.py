"""The force-torque estimator: an inference session checked against its model card.

The session comes in from the edge (:mod:`seaskin_gateway.onnx_session` opens an
onnxruntime one; anything with onnxruntime's ``get_inputs``/``get_outputs``/``run`` will
do). :func:`check_card` refuses a card whose taxel order and image cells differ from any
finger's skin, or whose output is not ``[fx, fy, fz, tz]`` in ``[N, N, N, N*m]``;
:meth:`Estimator.from_session` refuses a session whose input and output names and
shapes differ from the card's, or whose trial batch does not come out ``[batch, 4]``.
Every failure is a :class:`ModelError` saying what to do.

``run(images)`` takes tactile images ``[N, 1, H, W]`` (any N: batches across fingers and
samples, split into ``batch``-sized calls) and returns wrenches ``[N, 4]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .errors import ModelError
from .modelcard import CARD_FILE, OUTPUT_AXES, OUTPUT_UNITS, ModelCard
from .types import SkinGeometry


class Session(Protocol):
    """What the estimator needs of an inference session (onnxruntime's names)."""

    def get_inputs(self) -> Any: ...

    def get_outputs(self) -> Any: ...

    def run(self, output_names: Any, input_feed: Any) -> Any: ...


def check_card(card: ModelCard, model_path: Path, skins: Sequence[SkinGeometry]) -> None:
    """Raise :class:`ModelError` unless the card fits every skin and the gateway's output."""
    for skin in skins:
        card.check_geometry(skin, f"{model_path.parent / CARD_FILE}")
    if tuple(card.output_axes) != OUTPUT_AXES or tuple(card.output_units) != OUTPUT_UNITS:
        raise ModelError(f"{model_path}: the card says the output is "
                         f"{list(card.output_axes)} in {list(card.output_units)}; the "
                         f"gateway needs {list(OUTPUT_AXES)} in {list(OUTPUT_UNITS)}")


@dataclass
class Estimator:
    card: ModelCard
    model_path: Path
    session: Session
    batch: int = 256

    @staticmethod
    def from_session(card: ModelCard, model_path: Path, session: Session, *,
                     batch: int = 256) -> Estimator:
        """An estimator over ``session``, once its I/O matches the card."""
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
