"""One exception tree for everything seaskin raises on purpose.

CLI mains catch :class:`SeaskinError` and print its message (never a traceback): every
subclass carries a message a user can act on.
"""

from __future__ import annotations

from pathlib import Path


class SeaskinError(Exception):
    """Base of every error seaskin raises for a user to read."""


class ConfigError(SeaskinError):
    """A configuration file is missing, unreadable or has a bad value.

    The message names the file and the dotted key.
    """

    def __init__(self, path: str | Path | None, key: str | None, message: str) -> None:
        self.path = None if path is None else Path(path)
        self.key = key
        self.reason = message
        where = str(self.path) if self.path is not None else "<config>"
        if key:
            where += f": {key}"
        super().__init__(f"{where}: {message}")


class IcdError(SeaskinError):
    """The CAN interface control document (DBC) is missing or not the one expected."""


class FrameError(SeaskinError, ValueError):
    """A CAN frame cannot be decoded (wrong DLC, unknown id, bad field)."""


class ModelError(SeaskinError):
    """A model file or its card is missing, corrupt or does not match its contract."""


class DataError(SeaskinError):
    """Input data (a log, a dataset, a CSV) cannot be used as asked."""
