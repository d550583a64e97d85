"""Which model each finger runs: one for every finger, or one per skin by its serial.

``[model] path``: one model for every finger (checked against every finger's skin at
start). ``[model] folder``: a library of model folders (each ``model.onnx`` +
``card.json``); a finger gets the model whose card's ``serials`` name the serial its skin
sends in SKIN_ID (:meth:`ModelChooser.on_serials`, called with the assembler's
``take_serials``; the live service asks for them at start: :meth:`awaited_nodes`). Until
a finger's serial has come, and for a skin no card names, the finger has no model (its
wrenches NaN, flagged ``no_model``, taxels and contact as usual) and an alarm says so,
unless ``[model] generic`` names a model to use meanwhile: only then does a skin run a
model not calibrated for it.

A card's baseline patterns (``taxel_drift``) are those of the skins it names: with one
model for every finger they test only the fingers whose skin sends one of those serials
(:meth:`~.core.pipeline.Pipeline.set_drift`: another skin's baselines move along patterns
of its own, docs/host-tools.md); with a folder each skin's model is its own.

Every card in the folder is read and checked (sha256, duplicate serials) at start, so a
broken library stops the gateway with one line before it runs; a model's ONNX session is
made when a finger first needs it, once per model however many fingers share it.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .core.assemble import Assembler
from .core.baseline import DriftCheck
from .core.errors import ModelError
from .core.estimate import Estimator
from .core.flags import BIT, OodCheck
from .core.framebatch import BatchDecoder
from .core.gateway_config import GatewayConfig
from .core.modelcard import CARD_FILE, ModelCard
from .core.pipeline import FingerModel, Pipeline, WrenchBatch
from .core.types import Flag, SkinSerial
from .logs import CanLog
from .modelfiles import load_card
from .onnx_session import open_estimator

log = logging.getLogger(__name__)
_NO_MODEL = BIT[Flag.NO_MODEL]


@dataclass(frozen=True)
class LibraryModel:
    """One model of a library: its folder, model file and card."""

    folder: Path
    model_file: Path
    card: ModelCard


@dataclass(frozen=True)
class ModelLibrary:
    """The models of a folder, indexed by the serials their cards name."""

    folder: Path
    models: tuple[LibraryModel, ...]
    problems: tuple[str, ...]  # one line each: unreadable cards, duplicate serials

    @staticmethod
    def scan(folder: str | Path, *, verify: bool = True) -> ModelLibrary:
        """Every ``<folder>/<name>/card.json`` (checked); problems are collected."""
        root = Path(folder)
        if not root.is_dir():
            raise ModelError(f"{root}: not a model folder (a folder of model folders, each "
                             f"with model.onnx and {CARD_FILE})")
        models: list[LibraryModel] = []
        problems: list[str] = []
        for sub in sorted(p for p in root.iterdir() if p.is_dir()):
            if not (sub / CARD_FILE).exists():
                continue
            try:
                model_file, card = load_card(sub, verify=verify)
            except ModelError as exc:
                problems.append(str(exc))
                continue
            models.append(LibraryModel(sub, model_file, card))
        claims: dict[str, list[LibraryModel]] = {}
        for m in models:
            for s in m.card.serials:
                claims.setdefault(s, []).append(m)
        for serial, ms in sorted(claims.items()):
            if len(ms) > 1:
                problems.append(f"{root}: serial {serial} is named by "
                                + " and ".join(str(m.folder / CARD_FILE) for m in ms)
                                + "; keep one model per skin")
        return ModelLibrary(root, tuple(models), tuple(problems))

    def for_serial(self, serial: str) -> LibraryModel | None:
        for m in self.models:
            if serial in m.card.serials:
                return m
        return None

    def check(self) -> ModelLibrary:
        """Itself, or :class:`ModelError` with the first problem."""
        if self.problems:
            more = f" (and {len(self.problems) - 1} more: seaskin-host models check)" \
                if len(self.problems) > 1 else ""
            raise ModelError(self.problems[0] + more)
        return self


@dataclass(frozen=True)
class Assignment:
    """A finger's model now, and why: 'config' ([model] path), 'serial' (its card names
    the skin), 'generic' ([model] generic) or 'none'."""

    model: FingerModel | None
    source: str
    file: str = ""
    reason: str = ""  # why there is no model (the alarm's text)


def load_estimator(cfg: GatewayConfig) -> Estimator:
    """The one model of ``[model] path`` (for every finger)."""
    if cfg.model.path is None:
        raise ModelError(f"{cfg.source or '<config>'}: no [model] path or folder; give one, "
                         "or --model / --models")
    return _load(cfg, cfg.model.path)


def _load(cfg: GatewayConfig, path: Path) -> Estimator:
    return open_estimator(path, [f.skin for f in cfg.fingers], threads=cfg.model.threads,
                          batch=cfg.model.batch, verify=cfg.model.verify_sha256)


class ModelChooser:
    """Each finger's model (see the module docstring); its state goes into health."""

    def __init__(self, cfg: GatewayConfig, estimator: Estimator | None = None) -> None:
        self.cfg = cfg
        self.library: ModelLibrary | None = None
        self.single: Estimator | None = None
        self.generic: Assignment | None = None
        self._models: dict[Path, FingerModel] = {}  # model file → its one FingerModel
        self.serials: dict[str, str] = {}  # finger → its skin's serial
        self._alarmed: set[str] = set()
        # one model for every finger: its card's patterns, for the skins the card names
        self._single_drift: DriftCheck | None = None
        m = cfg.model
        if m.folder is None or estimator is not None:
            self.single = estimator if estimator is not None else load_estimator(cfg)
            shared = self._finger_model(self.single)
            if self.single.card.serials and shared.drift is not None:
                self._single_drift = shared.drift  # set per finger once its serial comes
                shared = self._models[self.single.model_path.resolve()] = replace(
                    shared, drift=None)
            default = Assignment(shared, "config", str(self.single.model_path))
        else:
            self.library = ModelLibrary.scan(m.folder, verify=m.verify_sha256).check()
            default = Assignment(None, "none", reason="no model: no skin serial yet")
            if m.generic is not None:
                est = _load(cfg, m.generic)
                self.generic = default = Assignment(self._finger_model(est), "generic",
                                                    str(est.model_path))
        self.assigned = {f.name: default for f in cfg.fingers}

    def _finger_model(self, est: Estimator) -> FingerModel:
        key = est.model_path.resolve()
        if key not in self._models:
            n = len(self.cfg.fingers[0].skin.taxels) if self.cfg.fingers else 0
            ood = OodCheck.from_stats(est.card.input_stats, n, str(est.model_path))
            if ood is None and self.cfg.flags.ood:
                log.warning("%s: the model card has no OOD statistics; out_of_distribution "
                            "is never set", est.model_path)
            drift = DriftCheck.from_stats(est.card.input_stats, n, str(est.model_path))
            self._models[key] = FingerModel(est.run, ood, est.card.name, est.sha256, drift)
        return self._models[key]

    def awaited_nodes(self) -> list[int]:
        """Nodes whose skin serial would choose a model and has not come yet (a skin sends
        it at boot and 1 Hz; a REQUEST_STATUS makes it answer at once)."""
        if self.library is None:
            return []
        return [f.node for f in self.cfg.fingers if f.name not in self.serials]

    def initial(self) -> dict[str, FingerModel | None]:
        """Each finger's model at start, for :class:`~.core.pipeline.Pipeline`."""
        return {name: a.model for name, a in self.assigned.items()}

    # -- serials ------------------------------------------------------------------------
    def on_serials(self, serials: Iterable[SkinSerial], pipeline: Pipeline) -> None:
        """Skins that announced (or changed) their serial: give their fingers a model."""
        for s in serials:
            f = self.cfg.finger_by_node(s.node)
            if f is None:
                continue
            self.serials[f.name] = s.serial
            if self.library is None:
                assert self.single is not None
                card = self.single.card
                named = not card.serials or s.serial in card.serials
                if not named:
                    log.warning("%s: skin %s; model %s was calibrated for %s%s", f.name,
                                s.serial or "(no serial)", card.name, ", ".join(card.serials),
                                "" if self._single_drift is None
                                else " (its baseline patterns left out: no taxel_drift)")
                if self._single_drift is not None:
                    pipeline.set_drift(f.name, self._single_drift if named else None)
                continue
            a = self._choose(s.serial)
            self.assigned[f.name] = a
            self._alarmed.discard(f.name)
            pipeline.set_model(f.name, a.model)
            if a.model is None:
                log.warning("%s: %s", f.name, a.reason)
            else:
                log.info("%s: skin %s → model %s (%s, %s)", f.name, s.serial or "(none)",
                         a.model.name, a.source, a.model.sha256[:12])

    def _choose(self, serial: str) -> Assignment:
        assert self.library is not None
        entry = self.library.for_serial(serial) if serial else None
        if entry is None:
            return self._fallback(f"no model for skin {serial}" if serial
                                  else "no model: the skin sends no serial")
        key = entry.model_file.resolve()
        if key not in self._models:
            try:
                self._finger_model(_load(self.cfg, entry.folder))
            except ModelError as exc:
                return self._fallback(f"model {entry.card.name} cannot run skin {serial}: "
                                      f"{exc}")
        return Assignment(self._models[key], "serial", str(entry.model_file))

    def _fallback(self, reason: str) -> Assignment:
        if self.generic is not None:
            return Assignment(self.generic.model, "generic", self.generic.file, reason)
        return Assignment(None, "none", reason=reason)

    # -- alarms and health --------------------------------------------------------------
    def alarms(self, batch: WrenchBatch) -> list[tuple[str, str, str]]:
        """('no_model', finger, text) for each finger that got samples without a model,
        once per finger until its model changes."""
        if not (batch.flags & _NO_MODEL).any():
            return []
        out = []
        for node in np.unique(batch.node[(batch.flags & _NO_MODEL) != 0]).tolist():
            f = self.cfg.finger_by_node(int(node))
            if f is None or f.name in self._alarmed:
                continue
            self._alarmed.add(f.name)
            out.append(("no_model", f.name, f"{f.name}: {self.assigned[f.name].reason}"))
        return out

    def current_alarms(self) -> list[str]:
        return sorted(f"no_model:{name}" for name, a in self.assigned.items()
                      if a.model is None)

    def health(self) -> dict[str, Any]:
        """The health payload's ``model``: name, sha256, file of the model (or of each in
        use), and per finger its model's name, sha256, source and the skin's serial."""
        fingers = {name: {"name": a.model.name if a.model else None,
                          "sha256": a.model.sha256 if a.model else None,
                          "source": a.source, "serial": self.serials.get(name),
                          "file": a.file}
                   for name, a in self.assigned.items()}
        if self.single is not None:
            return {"name": self.single.card.name, "sha256": self.single.sha256,
                    "file": str(self.single.model_path), "fingers": fingers}
        used = sorted({(a.model.name, a.model.sha256) for a in self.assigned.values()
                       if a.model is not None})
        assert self.library is not None
        return {"name": " ".join(f"{n}:{f['name'] or '-'}" for n, f in fingers.items()),
                "sha256": used[0][1] if len(used) == 1 else "",
                "file": str(self.library.folder), "fingers": fingers}


def first_skin_model(cfg: GatewayConfig, serial: str) -> Path | None:
    """``cfg``'s one model, or with a model folder the model it holds for ``serial``."""
    if cfg.model.folder is None:
        return cfg.model.path
    entry = ModelLibrary.scan(cfg.model.folder, verify=False).for_serial(serial)
    if entry is None:
        raise ModelError(f"{cfg.model.folder}: no model for skin {serial}; give one with "
                         "--model")
    return entry.folder


def log_serials(path: str | Path) -> list[SkinSerial]:
    """The skin serials sent on a CAN log, in order: each node's first and every change."""
    asm = Assembler()
    decoder = BatchDecoder(asm.icd)
    out: list[SkinSerial] = []
    for batch in CanLog(path).batches():
        asm.push_batch(batch, decoder)
        out += asm.take_serials()
        asm.take_arrays(), asm.take_depth(), asm.take_status()
    return out


def models_summary(chooser: ModelChooser) -> str:
    """One line for the gateway's start message."""
    if chooser.single is not None:
        return f"model {chooser.single.card.name} ({chooser.single.sha256[:12]})"
    assert chooser.library is not None
    generic = (f", generic {chooser.cfg.model.generic}" if chooser.cfg.model.generic
               else "")
    return (f"models from {chooser.library.folder} ({len(chooser.library.models)} in the "
            f"folder, chosen by skin serial{generic})")
