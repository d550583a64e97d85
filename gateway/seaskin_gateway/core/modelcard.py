"""The model card: the contract between a trained model and the gateway that runs it.

A model is a folder ``models/NAME/`` holding ``model.onnx`` and ``card.json``. The host
tools write the card when they export; the gateway checks it at load (file hash, input
shape, taxel order and image cells, units) before it runs a single sample, so a model
trained for another skin, layout or unit never produces a wrench.

``card.json`` (``format_version`` 1)::

    {
      "format_version": 1,
      "name": "seed7-cnn",
      "model_file": "model.onnx",
      "sha256": "…",
      "input":  {"name": "taxel_image", "shape": [null, 1, 7, 5], "dtype": "float32",
                 "quantity": "baseline-subtracted taxel volts", "units": "V",
                 "taxels": [{"name": "N1", "cell": [6, 2]}, …]},
      "output": {"name": "wrench", "shape": [null, 4],
                 "axes": ["fx", "fy", "fz", "tz"], "units": ["N", "N", "N", "N*m"]},
      "input_stats": {"mean": […], "std": […], "min": […], "max": […],
                      "ood_cov_inv": [[…]], "ood_threshold": 5.0},
      "training": {…}, "metrics": {…}, "code_revision": "…",
      "serials": ["SK-0001"], "generic": false, "created": "2026-12-18T03:30:00+00:00"
    }

``input_stats`` are per taxel, in the card's taxel order, in volts; ``ood_cov_inv`` and
``ood_threshold`` define the Mahalanobis distance beyond which the gateway flags a
sample out-of-distribution. Optional ``input_stats["baseline_patterns"]``:
``{"patterns": [[…] × k] × n, "limit_v": 0.02, "fitted_from": "…"}``, the directions
the skin's baselines move along together with pressure and temperature (orthonormal
columns, fitted from a clean run by ``seaskin-host models patterns``): a taxel whose
baseline moves more than ``limit_v`` off them since the last tare is flagged
``taxel_drift`` (:class:`.baseline.DriftCheck`, checked at load). Cards without it
load as before and never set the flag.

``serials`` names the skins (by the serial each sends in its SKIN_ID frames) the model
was calibrated for; a gateway with a model folder gives a finger the model whose card
names its skin. ``generic: true`` marks a model meant for any skin of this layout (a
gateway uses it only when its config names it). A card without these fields calibrated
no named skin (``serials`` empty, ``generic`` false). ``created``: when it was exported
(ISO 8601, UTC; empty if the card does not say).

Reading and writing card files, and the model file's sha256, happen at the edge
(:mod:`seaskin_gateway.modelfiles`); here the card is a value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .baseline import DriftCheck
from .errors import ModelError
from .types import SkinGeometry

CARD_FILE = "card.json"
MODEL_FILE = "model.onnx"
FORMAT_VERSION = 1
OUTPUT_AXES = ("fx", "fy", "fz", "tz")
OUTPUT_UNITS = ("N", "N", "N", "N*m")
INPUT_UNITS = "V"


@dataclass(frozen=True)
class ModelCard:
    name: str
    sha256: str
    input_name: str
    input_shape: tuple[int | None, ...]
    taxels: tuple[tuple[str, tuple[int, int]], ...]  # (name, cell) in model order
    output_name: str
    output_axes: tuple[str, ...] = OUTPUT_AXES
    output_units: tuple[str, ...] = OUTPUT_UNITS
    input_units: str = INPUT_UNITS
    model_file: str = MODEL_FILE
    input_stats: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    code_revision: str = ""
    serials: tuple[str, ...] = ()  # the skins it was calibrated for
    generic: bool = False  # meant for any skin of this layout
    created: str = ""  # ISO 8601 UTC time of export

    @property
    def taxel_names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.taxels)

    def to_json(self) -> dict[str, Any]:
        return {
            "format_version": FORMAT_VERSION,
            "name": self.name,
            "model_file": self.model_file,
            "sha256": self.sha256,
            "input": {
                "name": self.input_name,
                "shape": list(self.input_shape),
                "dtype": "float32",
                "quantity": "baseline-subtracted taxel volts",
                "units": self.input_units,
                "taxels": [{"name": n, "cell": list(c)} for n, c in self.taxels],
            },
            "output": {
                "name": self.output_name,
                "shape": [None, len(self.output_axes)],
                "axes": list(self.output_axes),
                "units": list(self.output_units),
            },
            "input_stats": self.input_stats,
            "training": self.training,
            "metrics": self.metrics,
            "code_revision": self.code_revision,
            "serials": list(self.serials),
            "generic": self.generic,
            "created": self.created,
        }

    def check_geometry(self, geometry: SkinGeometry, where: str = "model card") -> None:
        """Raise :class:`ModelError` unless the model was trained for this skin layout."""
        ours = tuple((t.name, t.cell) for t in geometry.taxels)
        if ours != self.taxels:
            raise ModelError(
                f"{where}: the model expects taxels {list(self.taxels)} but skin "
                f"{geometry.name!r} has {list(ours)}; train a model for this skin or fix "
                "the skin file")
        want = (1, *geometry.image_shape)
        if tuple(self.input_shape[1:]) != want:
            raise ModelError(f"{where}: input shape {list(self.input_shape)} does not match "
                             f"the skin's image {list(want)}")


def _need(d: dict[str, Any], key: str, typ: type, where: str) -> Any:
    if key not in d:
        raise ModelError(f"{where}: missing {key!r}")
    if not isinstance(d[key], typ):
        raise ModelError(f"{where}: {key!r} must be {typ.__name__}")
    return d[key]


def card_from_json(data: Any, where: str) -> ModelCard:
    if not isinstance(data, dict):
        raise ModelError(f"{where}: not a JSON object")
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise ModelError(f"{where}: format_version {version!r}, this gateway reads "
                         f"{FORMAT_VERSION}")
    inp = _need(data, "input", dict, where)
    out = _need(data, "output", dict, where)
    taxels = []
    for i, t in enumerate(_need(inp, "taxels", list, where + ": input")):
        if not (isinstance(t, dict) and isinstance(t.get("name"), str)
                and isinstance(t.get("cell"), list) and len(t["cell"]) == 2):
            raise ModelError(f"{where}: input.taxels[{i}] must be {{name, cell: [row, col]}}")
        taxels.append((t["name"], (int(t["cell"][0]), int(t["cell"][1]))))
    shape = tuple(None if s is None else int(s) for s in _need(inp, "shape", list, where))
    units = inp.get("units", INPUT_UNITS)
    if units != INPUT_UNITS:
        raise ModelError(f"{where}: input units {units!r}; the gateway feeds volts ('V')")
    serials = data.get("serials", [])
    if not (isinstance(serials, list) and all(isinstance(x, str) and x for x in serials)):
        raise ModelError(f"{where}: 'serials' must be a list of skin serials (strings)")
    generic = data.get("generic", False)
    if not isinstance(generic, bool):
        raise ModelError(f"{where}: 'generic' must be true or false")
    stats = data.get("input_stats") or {}
    if not isinstance(stats, dict):
        raise ModelError(f"{where}: 'input_stats' must be an object")
    DriftCheck.from_stats(stats, len(taxels), where)  # malformed patterns: refused here
    return ModelCard(
        name=_need(data, "name", str, where),
        sha256=_need(data, "sha256", str, where),
        input_name=_need(inp, "name", str, where + ": input"),
        input_shape=shape,
        taxels=tuple(taxels),
        output_name=_need(out, "name", str, where + ": output"),
        output_axes=tuple(out.get("axes", OUTPUT_AXES)),
        output_units=tuple(out.get("units", OUTPUT_UNITS)),
        model_file=data.get("model_file", MODEL_FILE),
        input_stats=dict(stats),
        training=dict(data.get("training") or {}),
        metrics=dict(data.get("metrics") or {}),
        code_revision=str(data.get("code_revision", "")),
        serials=tuple(serials),
        generic=generic,
        created=str(data.get("created", "")),
    )
