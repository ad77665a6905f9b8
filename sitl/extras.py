"""Optional dependencies (the package's extras): a clear one-line error when one is missing."""

from __future__ import annotations

import importlib
from types import ModuleType

from sitl import DISTRIBUTION


class MissingExtra(ImportError):
    """An optional dependency is not installed; the message says how to install it."""

    def __init__(self, module: str, extra: str, purpose: str) -> None:
        self.module = module
        self.extra = extra
        self.install = f"pip install '{DISTRIBUTION}[{extra}]'"
        super().__init__(f"{purpose} needs {module}, which is not installed: {self.install}")


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import module, or raise MissingExtra naming the extra that brings it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if exc.name is not None and module.split(".")[0] != exc.name.split(".")[0]:
            raise   # the module is there but broken: not a missing extra, show it as it is
        raise MissingExtra(module, extra, purpose) from None
