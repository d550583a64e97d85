"""TOML configuration, validated on load (parsing and checks; the files are read at the
edge, :mod:`seaskin_gateway.config_files`).

Every module that reads a config section does so through a :class:`Section`, so that
every error names the file and the dotted key::

    sec = parse_toml(text, path)          # the edge reads the file (config_files.load_toml)
    bus = sec.section("bus")
    interface = bus.get("interface", str, default="socketcan", choices=("socketcan", ...))

Unknown keys are errors too (a typo must not silently fall back to a default): call
:meth:`Section.done` after reading a table.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from .errors import ConfigError

T = TypeVar("T")

_MISSING: Any = object()

_TYPE_NAMES = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
               list: "an array", dict: "a table"}


Exists = Callable[[Path], bool]


def parse_toml(text: bytes | str, path: str | Path | None = None, *,
               exists: Exists | None = None) -> Section:
    """TOML text (read from ``path``) as a :class:`Section`; errors name the file.

    ``exists`` checks the paths that :meth:`Section.get_path` must find (the edge passes
    the file system's; without it they are not checked)."""
    p = None if path is None else Path(path)
    try:
        data = tomllib.loads(text.decode("utf-8") if isinstance(text, bytes) else text)
    except UnicodeDecodeError:
        raise ConfigError(p, None, "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(p, None, f"invalid TOML: {exc}") from None
    return Section(data, p, "", exists)


def section_from_dict(data: dict[str, Any], path: str | Path | None = None, *,
                      exists: Exists | None = None) -> Section:
    """A :class:`Section` over an in-memory table (defaults, tests, flags)."""
    return Section(data, None if path is None else Path(path), "", exists)


class Section:
    """A TOML table with typed, validated access. Errors name file and key."""

    def __init__(self, data: dict[str, Any], path: Path | None, prefix: str,
                 exists: Exists | None = None) -> None:
        self._data = data
        self.path = path
        self.prefix = prefix
        self._exists = exists
        self._read: set[str] = set()

    # -- helpers ---------------------------------------------------------------
    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str | None, message: str) -> ConfigError:
        return ConfigError(self.path, self.key(name) if name else (self.prefix or None), message)

    def __contains__(self, name: str) -> bool:
        return name in self._data

    def keys(self) -> Iterable[str]:
        return self._data.keys()

    @property
    def raw(self) -> dict[str, Any]:
        return self._data

    # -- typed access ----------------------------------------------------------
    def get(
        self,
        name: str,
        typ: type[T],
        default: Any = _MISSING,
        *,
        choices: Sequence[Any] | None = None,
        min: float | None = None,
        max: float | None = None,
    ) -> Any:
        """The value at ``name``, checked against ``typ`` (ints are accepted as floats)."""
        self._read.add(name)
        if name not in self._data:
            if default is _MISSING:
                raise self.error(name, "required key is missing")
            return default
        value = self._data[name]
        if typ is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if (typ is int and isinstance(value, bool)) or not isinstance(value, typ):
            raise self.error(
                name, f"must be {_TYPE_NAMES.get(typ, typ.__name__)}, not {value!r}"
            )
        if choices is not None and value not in choices:
            raise self.error(name, f"must be one of {', '.join(map(repr, choices))}, not {value!r}")
        if min is not None and value < min:  # type: ignore[operator]
            raise self.error(name, f"must be >= {min}, not {value!r}")
        if max is not None and value > max:  # type: ignore[operator]
            raise self.error(name, f"must be <= {max}, not {value!r}")
        return value

    def get_list(
        self, name: str, item: type[T], default: Any = _MISSING, *, length: int | None = None
    ) -> list[T]:
        """An array whose items are all ``item`` (ints accepted as floats)."""
        values = self.get(name, list, default)
        if values is None:
            return []
        out: list[Any] = []
        for i, v in enumerate(values):
            if item is float and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            if (item is int and isinstance(v, bool)) or not isinstance(v, item):
                raise self.error(
                    f"{name}[{i}]", f"must be {_TYPE_NAMES.get(item, item.__name__)}, not {v!r}"
                )
            out.append(v)
        if length is not None and len(out) != length:
            raise self.error(name, f"must have {length} items, not {len(out)}")
        return out

    def get_path(self, name: str, default: Any = _MISSING, *, must_exist: bool = False) -> Any:
        """A path, relative to the config file's folder unless absolute."""
        value = self.get(name, str, default)
        if value is None:
            return None
        p = Path(value).expanduser()
        if not p.is_absolute() and self.path is not None:
            p = self.path.parent / p
        if must_exist and self._exists is not None and not self._exists(p):
            raise self.error(name, f"no such file: {p}")
        return p

    def section(self, name: str, *, required: bool = False) -> Section:
        """A sub-table (empty if absent and not required)."""
        self._read.add(name)
        if name not in self._data:
            if required:
                raise self.error(name, "required table is missing")
            return Section({}, self.path, self.key(name), self._exists)
        value = self._data[name]
        if not isinstance(value, dict):
            raise self.error(name, f"must be a table, not {value!r}")
        return Section(value, self.path, self.key(name), self._exists)

    def sections(self, name: str) -> list[Section]:
        """An array of tables (``[[name]]``)."""
        self._read.add(name)
        value = self._data.get(name, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(name, "must be an array of tables ([[...]])")
        return [Section(v, self.path, f"{self.key(name)}[{i}]", self._exists)
                for i, v in enumerate(value)]

    def done(self) -> None:
        """Raise for any key that was never read: it is a typo or belongs elsewhere."""
        unknown = sorted(set(self._data) - self._read)
        if unknown:
            raise self.error(unknown[0], "unknown key" + (
                f" (also unknown: {', '.join(unknown[1:])})" if len(unknown) > 1 else ""))
