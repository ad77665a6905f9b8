"""TOML configs validated into typed, frozen structures."""

from __future__ import annotations

from typing import Any

from sitl.config.errors import ConfigError

__all__ = ["ConfigError", "load_scenario", "load_vehicle"]


def __getattr__(name: str) -> Any:
    # the loaders pull in pydantic (~0.2 s): only when asked, so `sitl run` can say hello first
    if name in ("load_scenario", "load_vehicle"):
        from sitl.config import loader

        return getattr(loader, name)
    raise AttributeError(f"module 'sitl.config' has no attribute {name!r}")
