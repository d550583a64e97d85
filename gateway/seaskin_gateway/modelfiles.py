"""Model folders on disk: reading and writing ``card.json``, hashing ``model.onnx``.

A model is a folder ``models/NAME/`` holding ``model.onnx`` and ``card.json``
(:mod:`seaskin_gateway.core.modelcard` describes the card). :func:`load_card` reads
and checks a card and, with ``verify``, that the model file's sha256 is the card's;
:func:`save_card` writes one atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

from .core.errors import ModelError
from .core.modelcard import CARD_FILE, MODEL_FILE, ModelCard, card_from_json


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()



def resolve_model(path: str | Path) -> tuple[Path, Path]:
    """(model file, card file) for a model folder, or for a model file beside its card."""
    p = Path(path)
    if p.is_dir():
        return p / MODEL_FILE, p / CARD_FILE
    return p, p.parent / CARD_FILE


def load_card(path: str | Path, *, verify: bool = True) -> tuple[Path, ModelCard]:
    """Read and check a model's card; returns (model file, card). Errors say what to do."""
    model_path, card_path = resolve_model(path)
    if not card_path.exists():
        if not model_path.exists():
            raise ModelError(f"{path}: no model here (expected {MODEL_FILE} and {CARD_FILE}); "
                             "train one with `seaskin-host train` or point --model at a "
                             "model folder")
        raise ModelError(f"{card_path}: model card missing; a model without its card cannot "
                         "be checked; re-export it with `seaskin-host train`")
    try:
        data = json.loads(card_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"{card_path}: unreadable model card: {exc}") from None
    card = card_from_json(data, str(card_path))
    model_path = card_path.parent / card.model_file
    if not model_path.exists():
        raise ModelError(f"{model_path}: model file missing (named by {card_path})")
    if verify:
        actual = file_sha256(model_path)
        if actual != card.sha256:
            raise ModelError(f"{model_path}: sha256 {actual[:12]}… does not match its card "
                             f"({card.sha256[:12]}…): the file was changed or corrupted; "
                             "re-export the model")
    return model_path, card


def save_card(card: ModelCard, folder: str | Path) -> Path:
    """Write ``card.json`` atomically (temp file, fsync, rename)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / CARD_FILE
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".card.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(card.to_json(), f, indent=2)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; the gateway may run as another user
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
