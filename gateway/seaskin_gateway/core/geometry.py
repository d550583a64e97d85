"""Skin geometry from TOML: which taxel is where, wired to which channel, in which cell.

The files are read at the edge (:func:`seaskin_gateway.config_files.load_skin`)."""

from __future__ import annotations

import math

from .config import Section
from .types import CHANNELS_PER_NODE, SkinGeometry, Taxel, TaxelKind


def skin_from_section(sec: Section) -> SkinGeometry:
    skin = sec.section("skin", required=True)
    name = skin.get("name", str)
    source = skin.get("source", str, "")
    shape = skin.get_list("image_shape", int, length=2)
    if min(shape) < 1:
        raise skin.error("image_shape", f"must be positive, not {shape}")
    skin.done()
    taxels: list[Taxel] = []
    seen_names: set[str] = set()
    seen_channels: set[int] = set()
    seen_cells: set[tuple[int, int]] = set()
    tables = sec.sections("taxel")
    if not tables:
        raise sec.error("taxel", "a skin needs at least one [[taxel]]")
    for t in tables:
        tname = t.get("name", str)
        if tname in seen_names:
            raise t.error("name", f"duplicate taxel name {tname!r}")
        kind = TaxelKind(t.get("kind", str, choices=[k.value for k in TaxelKind]))
        channel = t.get("channel", int, min=0, max=CHANNELS_PER_NODE - 1)
        if channel in seen_channels:
            raise t.error("channel", f"channel {channel} is wired to two taxels")
        pos = t.get_list("position_mm", float, length=2)
        axis = t.get_list("axis", float, length=3)
        norm = math.sqrt(sum(a * a for a in axis))
        if norm < 1e-9:
            raise t.error("axis", "must not be the zero vector")
        cell = t.get_list("cell", int, length=2)
        if not (0 <= cell[0] < shape[0] and 0 <= cell[1] < shape[1]):
            raise t.error("cell", f"{cell} is outside the {shape[0]}x{shape[1]} image")
        if tuple(cell) in seen_cells:
            raise t.error("cell", f"cell {cell} holds two taxels")
        t.done()
        seen_names.add(tname)
        seen_channels.add(channel)
        seen_cells.add((cell[0], cell[1]))
        taxels.append(Taxel(tname, kind, channel, (pos[0], pos[1]),
                            (axis[0] / norm, axis[1] / norm, axis[2] / norm),
                            (cell[0], cell[1])))
    sec.done()
    return SkinGeometry(name, tuple(taxels), (shape[0], shape[1]), source)
