"""ONNX export, the ONNX Runtime vs torch check, and the model card."""

from __future__ import annotations

import io
import subprocess
import warnings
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

INPUT_NAME = "taxel_image"
OUTPUT_NAME = "wrench"
ORT_TOLERANCE = 1e-5
OOD_QUANTILE = 0.999
OOD_MARGIN = 1.5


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


def input_stats(taxel_v: npt.NDArray[np.floating]) -> dict[str, Any]:
    """Per-taxel statistics and the Mahalanobis out-of-distribution gate.

    The gateway flags a sample when sqrt((v − mean)ᵀ · ood_cov_inv · (v − mean)) exceeds
    ``ood_threshold``: the training set's 99.9th-percentile distance × 1.5.
    """
    v = np.asarray(taxel_v, dtype=np.float64)
    mean = v.mean(axis=0)
    cov = np.cov(v, rowvar=False)
    cov += np.eye(len(mean)) * max(1e-12, 1e-6 * float(np.trace(cov)) / len(mean))
    inv = np.linalg.inv(cov)
    d = np.sqrt(np.einsum("ni,ij,nj->n", v - mean, inv, v - mean))
    return {"mean": mean.tolist(), "std": v.std(axis=0).tolist(),
            "min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist(),
            "ood_cov_inv": inv.tolist(),
            "ood_threshold": float(np.quantile(d, OOD_QUANTILE) * OOD_MARGIN),
            "ood_distance": "sqrt((v - mean)^T ood_cov_inv (v - mean)), v in volts"}


def code_revision() -> str:
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev.strip() or "unknown"


def _serials(training: dict[str, Any]) -> tuple[str, ...]:
    """The skin the dataset was recorded on (its SKIN_ID serial), if the dataset says."""
    serial = (training.get("dataset") or {}).get("serial")
    return (serial,) if isinstance(serial, str) and serial else ()


def write_model(folder: str | Path, name: str, blob: bytes, geometry: SkinGeometry,
                taxel_v_train: npt.NDArray[np.floating], training: dict[str, Any],
                metrics: dict[str, Any]) -> ModelCard:
    """Write ``model.onnx`` and its card (sha256 of the bytes written) into ``folder``."""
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
        input_stats=input_stats(taxel_v_train), training=training, metrics=metrics,
        code_revision=code_revision(), serials=_serials(training),
        created=datetime.now(UTC).isoformat(timespec="seconds"))
    save_card(card, folder)
    return card
