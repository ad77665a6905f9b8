"""TOML configs validated into typed, frozen structures."""

from sitl.config.errors import ConfigError
from sitl.config.loader import load_scenario, load_vehicle

__all__ = ["ConfigError", "load_scenario", "load_vehicle"]
