"""DBC files: read from disk once a process and parsed by the core
(:func:`seaskin_gateway.core.icd.icd_from_dbc`). Installed as the core's ICD loader
when the package is imported, so ``load_icd()`` anywhere reads through here."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from .core.errors import IcdError
from .core.icd import Icd, default_dbc_path, icd_from_dbc


def load_dbc(path: str | Path | None = None) -> Icd:
    """The ICD of the DBC at ``path`` (default: the packaged one), cached by path."""
    return _load(str(Path(path).resolve()) if path is not None else str(default_dbc_path()))


@lru_cache(maxsize=8)
def _load(path: str) -> Icd:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise IcdError(f"{path}: DBC file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise IcdError(f"{path}: cannot read this DBC: {exc}") from None
    return icd_from_dbc(text, path)
