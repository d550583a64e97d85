"""TOML configuration, validated on load (parsing and checks; the files are read at the
edge, :mod:`seaskin_gateway.config_files`).

Every module that reads a config section does so through a :class:`Section`, so that
every error names the file and the dotted key::

    sec = parse_toml(text, path)          # the edge reads the file (config_files.load_toml)
    bus = sec.section("bus")
    interface = bus.get("interface", str, default="socketcan", choices=("socketcan", ...))

Unknown keys are errors too (a typo must not silently fall back to a default): call
:meth:`Section.done` after reading a table.

A table whose keys are the fields of a frozen dataclass is read by :func:`read_table`:
key names, types and defaults come from the dataclass, limits from each field's
:func:`setting` (so every default is written once, in the dataclass)::

    @dataclass(frozen=True)
    class BusConfig:
        window: int = setting(4, min=1, max=64)
        bitrate: int | None = setting(None, min=10_000)
        interface: str = "remote"

    bus = read_table(sec, "bus", BusConfig)
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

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


# -- dataclass tables ---------------------------------------------------------------
def limits(*, min: float | None = None, max: float | None = None,
           choices: Sequence[Any] | None = None, must_exist: bool = False,
           check: Callable[[Any], object] | None = None) -> dict[str, Any]:
    """A field's metadata for :func:`read_fields`: the bounds of a number, the allowed
    values, whether a path must exist, and ``check`` (raises ``ValueError`` to refuse)."""
    return {"min": min, "max": max, "choices": choices, "must_exist": must_exist,
            "check": check}


def setting(default: Any, **kw: Any) -> Any:
    """A dataclass field with ``default`` and the :func:`limits` ``kw``."""
    return dataclasses.field(default=default, metadata=limits(**kw))


def read_fields(sec: Section, cls: type, *, only: Iterable[str] | None = None,
                skip: Iterable[str] = ()) -> dict[str, Any]:
    """The values of ``cls``'s fields from ``sec``: one key per field, same name, its
    type (``bool``, ``int``, ``float``, ``str``, ``Path``, ``tuple[str, ...]``, each maybe
    ``| None``), its default (a field without one is a required key) and its limits."""
    hints = get_type_hints(cls)
    wanted = None if only is None else set(only)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name in skip or (wanted is not None and f.name not in wanted):
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = _MISSING
        value = _read_field(sec, f.name, hints[f.name], default, f.metadata)
        check = f.metadata.get("check")
        if check is not None and value is not None:
            try:
                check(value)
            except ValueError as exc:
                raise sec.error(f.name, str(exc)) from None
        out[f.name] = value
    return out


def read_table(sec: Section, name: str, cls: type[T]) -> T:
    """Table ``name`` of ``sec`` as a ``cls`` (see :func:`read_fields`); unknown keys are
    errors."""
    table = sec.section(name)
    value = cls(**read_fields(table, cls))
    table.done()
    return value


def _read_field(sec: Section, name: str, tp: Any, default: Any,
                meta: Mapping[str, Any]) -> Any:
    if get_origin(tp) in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"{name}: cannot read a {tp} from TOML")
        tp = args[0]
    lim = {k: meta[k] for k in ("min", "max", "choices") if meta.get(k) is not None}
    if tp in (bool, int, float, str):
        return sec.get(name, tp, default, **lim)
    if tp is Path:
        d = default if default is _MISSING or default is None else str(default)
        return sec.get_path(name, d, must_exist=bool(meta.get("must_exist")))
    if get_origin(tp) is tuple and get_args(tp)[1:] == (Ellipsis,):
        item = get_args(tp)[0]
        d = default if default is _MISSING else list(default)
        return tuple(sec.get_list(name, item, d))
    raise TypeError(f"{name}: cannot read a {tp} from TOML")
