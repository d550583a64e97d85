"""Configuration files: the gateway config and skin geometry files, read from disk.

Parsing and validation are in the pure core (:mod:`seaskin_gateway.core.config`,
:mod:`~seaskin_gateway.core.gateway_config`, :mod:`~seaskin_gateway.core.geometry`);
here the files are read, and the paths a config names are checked to exist. Every
error names the file and the dotted key.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .core.config import Section, parse_toml
from .core.errors import ConfigError
from .core.gateway_config import GatewayConfig, config_from_section
from .core.geometry import skin_from_section
from .core.types import SkinGeometry

DEMO_CONFIG = "demo.toml"
DEFAULT_SKIN = "skin_seed7.toml"


def _packaged(name: str) -> Path:
    return Path(str(resources.files("seaskin_gateway") / "data" / name))


def demo_config_path() -> Path:
    return _packaged(DEMO_CONFIG)


def default_skin_path() -> Path:
    return _packaged(DEFAULT_SKIN)


def load_toml(path: str | Path) -> Section:
    """Read a TOML file into a :class:`Section`; errors name the file."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(p, None, "file not found") from None
    except OSError as exc:
        raise ConfigError(p, None, f"cannot read: {exc.strerror or exc}") from None
    return parse_toml(text, p, exists=Path.exists)


def load_skin(path: str | Path | None = None) -> SkinGeometry:
    """Load a skin geometry file (default: the seed's seven-taxel skin)."""
    return skin_from_section(load_toml(path if path is not None else default_skin_path()))


def load_gateway_config(path: str | Path | None = None) -> GatewayConfig:
    """Read a gateway config (default: the demo's) and the skins it names."""
    return config_from_section(load_toml(path if path is not None else demo_config_path()),
                               load_skin)
