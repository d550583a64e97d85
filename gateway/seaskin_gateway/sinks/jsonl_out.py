"""JSON Lines output of the replay: one ``schema.wrench_row`` per completed sample."""

from __future__ import annotations

from pathlib import Path
from typing import IO

from ..core.errors import DataError
from ..core.gateway_config import GatewayConfig
from ..core.pipeline import WrenchBatch
from .base import Sink
from .records import wrench_rows


class JsonlOut(Sink):
    name = "jsonl"

    def __init__(self, path: str | Path, cfg: GatewayConfig) -> None:
        self.path = Path(path)
        try:
            self._f: IO[bytes] = open(self.path, "wb")  # noqa: SIM115
        except OSError as exc:
            raise DataError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        self._names = {f.node: f.name for f in cfg.fingers}
        self.records = 0

    def on_wrenches(self, batch: WrenchBatch) -> None:
        rows = wrench_rows(batch, self._names)
        if rows:
            self._f.write(b"\n".join(rows))
            self._f.write(b"\n")
            self.records += len(rows)

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def open_output(path: str | Path, cfg: GatewayConfig) -> Sink:
    """A file sink chosen by suffix: ``.jsonl`` or ``.mcap``."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".jsonl":
        return JsonlOut(p, cfg)
    if suffix == ".mcap":
        from .mcap_out import McapOut

        return McapOut(p, cfg)
    raise DataError(f"{p}: output must end in .jsonl or .mcap, not {suffix or '(none)'!r}")
