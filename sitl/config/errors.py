"""The one error a bad config produces: file, key and what is allowed, in one line."""

from __future__ import annotations


class ConfigError(Exception):
    """A config file that cannot be used.  ``str()`` is the whole user-facing message."""

    def __init__(self, path: str, key: str | None, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        where = f"{path}: key '{key}'" if key else path
        super().__init__(f"{where}: {problem}")
