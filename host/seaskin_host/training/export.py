"""ONNX export, the ONNX Runtime vs torch check, and the model card."""

from __future__ import annotations

import io
import subprocess
import warnings
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from seaskin_gateway.core.errors import ModelError
from seaskin_gateway.core.modelcard import MODEL_FILE, OUTPUT_AXES, ModelCard
from seaskin_gateway.core.types import SkinGeometry
from seaskin_gateway.modelfiles import file_sha256, save_card
from torch import nn

from .nets import CnnShape, tactile_cnn

INPUT_NAME = "taxel_image"
#: The torch weights beside ``model.onnx`` (not read by the gateway): what
#: ``seaskin-host train --init MODEL`` starts from.
TORCH_FILE = "weights.pt"
OUTPUT_NAME = "wrench"
ORT_TOLERANCE = 1e-5


def onnx_bytes(model: nn.Module, example: npt.NDArray[np.float32]) -> bytes:
    """Serialise ``model`` with a dynamic batch axis (TorchScript exporter: one file)."""
    model.eval()
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation notice
        torch.onnx.export(model, (torch.as_tensor(example[:2]),), buf,  # type: ignore[arg-type]
                          input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                          dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
                          opset_version=17, dynamo=False)
    return buf.getvalue()


def ort_predict(model_file: str | Path | bytes, images: npt.NDArray[np.float32],
                batch: int = 4096) -> npt.NDArray[np.float64]:
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    src = model_file if isinstance(model_file, bytes) else str(model_file)
    sess = ort.InferenceSession(src, opts, providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    out = [sess.run(None, {name: np.ascontiguousarray(images[i:i + batch], np.float32)})[0]
           for i in range(0, len(images), batch)]
    return np.concatenate(out).astype(np.float64)


def check_ort_matches_torch(blob: bytes, model: nn.Module,
                            images: npt.NDArray[np.float32]) -> float:
    """Max |ORT − torch| over ``images``; raises unless within ORT_TOLERANCE."""
    from .fit import predict

    diff = float(np.max(np.abs(ort_predict(blob, images) - predict(model, images))))
    if not diff <= ORT_TOLERANCE:
        raise ModelError(f"ONNX Runtime and torch disagree by {diff:.3g} (> {ORT_TOLERANCE})")
    return diff


def code_revision() -> str:
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev.strip() or "unknown"


def _serials(training: dict[str, Any]) -> tuple[str, ...]:
    """The skins the datasets were recorded on (their SKIN_ID serials, where the datasets
    say), each once in order; none for a generic model (it is for any skin)."""
    if training.get("generic"):
        return ()
    sources = [d.get("source") or {} for d in training.get("datasets") or []]
    if not sources:
        sources = [training.get("dataset") or {}]
    found = [s.get("serial") for s in sources]
    return tuple(dict.fromkeys(x for x in found if isinstance(x, str) and x))


def write_model(folder: str | Path, name: str, blob: bytes, geometry: SkinGeometry,
                stats: dict[str, Any], training: dict[str, Any],
                metrics: dict[str, Any]) -> ModelCard:
    """Write ``model.onnx`` and its card (sha256 of the bytes written) into ``folder``;
    ``stats`` are its ``input_stats`` (:func:`.ood.fit_ood`)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / MODEL_FILE
    path.write_bytes(blob)
    rows, cols = geometry.image_shape
    card = ModelCard(
        name=name, sha256=file_sha256(path), input_name=INPUT_NAME,
        input_shape=(None, 1, rows, cols),
        taxels=tuple((t.name, t.cell) for t in geometry.taxels),
        output_name=OUTPUT_NAME, output_axes=OUTPUT_AXES,
        input_stats=stats, training=training, metrics=metrics,
        code_revision=code_revision(), serials=_serials(training),
        generic=bool(training.get("generic", False)),
        created=datetime.now(UTC).isoformat(timespec="seconds"))
    save_card(card, folder)
    return card


def save_torch(model: nn.Module, shape: CnnShape, image_shape: tuple[int, ...],
               folder: str | Path) -> Path:
    """The CNN's weights and shape, for a later fit that starts from it (``--init``)."""
    path = Path(folder) / TORCH_FILE
    torch.save({"state": model.state_dict(), "cnn": asdict(shape),
                "image_shape": list(image_shape)}, path)
    return path


def load_torch(folder: str | Path) -> tuple[nn.Module, CnnShape]:
    """The CNN saved by :func:`save_torch` in a model folder; errors say what to do."""
    path = Path(folder) / TORCH_FILE
    if not path.exists():
        raise ModelError(f"{path}: no torch weights beside the model (only models trained "
                         "by this version of `seaskin-host train` can be fitted further)")
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
        cnn = saved["cnn"]
        shape = CnnShape(conv=tuple(cnn["conv"]), dense=int(cnn["dense"]),
                         activation=str(cnn["activation"]),
                         linear_skip=bool(cnn["linear_skip"]))
        dummy = np.zeros((1, *[int(d) for d in saved["image_shape"]]), np.float32)
        model = tactile_cnn(dummy, np.zeros((1, len(OUTPUT_AXES))), shape)
        model.load_state_dict(saved["state"])
    except (OSError, KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise ModelError(f"{path}: unusable torch weights: {exc}") from None
    model.eval()
    return model, shape
