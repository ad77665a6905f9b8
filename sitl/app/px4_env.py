"""PX4 SITL's environment variables, read by `sitl run` (command-line options win over them).

- ``PX4_HOME_LAT``, ``PX4_HOME_LON`` (degrees), ``PX4_HOME_ALT`` (m AMSL): the home position;
  each one replaces its own part of the scenario's ``[home]`` (default: PX4 SITL's home).
- ``PX4_SIM_SPEED_FACTOR``: the speed factor of the real-time clock.

Only this module reads them, and only for `sitl run`; an empty variable counts as unset.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # pydantic is imported only once a home is built (after the boot beacon)
    from sitl.config.schema import HomeConfig

HOME_VARS = ("PX4_HOME_LAT", "PX4_HOME_LON", "PX4_HOME_ALT")
SPEED_VAR = "PX4_SIM_SPEED_FACTOR"
HELP = (f"environment: {', '.join(HOME_VARS)} and {SPEED_VAR} are honoured as in PX4 SITL; "
        "--home and --speed-factor win over them")


class EnvError(ValueError):
    """A PX4 variable holds something unusable (one line, names the variable)."""


def _number(env: Mapping[str, str], name: str) -> float | None:
    text = env.get(name, "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise EnvError(f"{name}={text!r}: not a number") from None
    if not math.isfinite(value):
        raise EnvError(f"{name}={text!r}: must be a finite number")
    return value


def home_from_env(env: Mapping[str, str], base: "HomeConfig") -> "HomeConfig | None":
    """The home the PX4_HOME_* variables give on top of base, or None when none is set."""
    lat, lon, alt = (_number(env, name) for name in HOME_VARS)
    if lat is None and lon is None and alt is None:
        return None
    if lat is not None and not -90.0 <= lat <= 90.0:
        raise EnvError(f"PX4_HOME_LAT={lat:g}: must be within -90..90 degrees")
    if lon is not None and not -180.0 <= lon <= 180.0:
        raise EnvError(f"PX4_HOME_LON={lon:g}: must be within -180..180 degrees")
    from sitl.config.schema import HomeConfig

    return HomeConfig(latitude=base.latitude if lat is None else lat,
                      longitude=base.longitude if lon is None else lon,
                      altitude=base.altitude if alt is None else alt)


def speed_factor_from_env(env: Mapping[str, str], minimum: float) -> float | None:
    """PX4_SIM_SPEED_FACTOR, or None when unset."""
    value = _number(env, SPEED_VAR)
    if value is not None and value < minimum:
        raise EnvError(f"{SPEED_VAR}={value:g}: must be >= {minimum:g}")
    return value
