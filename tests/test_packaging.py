"""Packaging: a distribution name of our own, one version, the license, typed package data, and
every third-party import of the package declared with bounds."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import subprocess
import sys
import tomllib

import sitl
from live_vehicle import ROOT

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PROJECT = PYPROJECT["project"]
# import name -> distribution (or the extra that brings it)
IMPORTS = {"numpy": "numpy", "numba": "numba", "pydantic": "pydantic",
           "annotated_types": "annotated-types", "pymavlink": "pymavlink",
           "fastcrc": "fastcrc", "zenoh": "eclipse-zenoh", "matplotlib": "plot",
           "pytest": "pytest"}   # pytest: only the plugin imports it, and only pytest loads it


def _requirement(name: str, requirements: list[str]) -> str:
    return next(r for r in requirements if re.split(r"[<>=!~; ]", r)[0] == name)


def test_one_name_and_one_version_everywhere():
    assert PROJECT["name"] == sitl.DISTRIBUTION == "sitl-quadcopter"
    assert "version" not in PROJECT and PROJECT["dynamic"] == ["version"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "sitl.__version__"}
    assert importlib.metadata.version(sitl.DISTRIBUTION) == sitl.__version__
    out = subprocess.run([sys.executable, "-m", "sitl", "--version"], capture_output=True,
                         text=True, check=True).stdout
    assert out == f"sitl-quadcopter {sitl.__version__}\n"
    assert f"## {sitl.__version__}" in (ROOT / "CHANGELOG.md").read_text()
    scripts = PROJECT["scripts"]
    assert scripts == {"sitl": "sitl.app.cli:main"}


def test_license_is_an_spdx_expression_with_its_file():
    assert PROJECT["license"] == "MIT" and PROJECT["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert any(c.startswith("Typing :: Typed") for c in PROJECT["classifiers"])
    requires = PYPROJECT["build-system"]["requires"]
    assert _requirement("setuptools", requires) == "setuptools>=77"   # SPDX license support


def test_typed_package_data_ships_real_files():
    data = PYPROJECT["tool"]["setuptools"]["package-data"]["sitl"]
    assert {"py.typed", "presets/*.toml", "autopilot/*.toml"} <= set(data)
    assert (ROOT / "sitl" / "py.typed").is_file()
    for preset in (ROOT / "sitl" / "presets").glob("*.toml"):
        assert preset.is_file() and not preset.is_symlink()
    assert not [p for p in (ROOT / "sitl").rglob("*") if p.is_symlink()]


def test_every_dependency_has_a_lower_bound_and_pymavlink_an_upper_one():
    deps = PROJECT["dependencies"]
    extras = PROJECT["optional-dependencies"]
    for req in deps + [r for group in extras.values() for r in group]:
        assert ">=" in req, req
    assert "<2.5" in _requirement("pymavlink", deps)   # the fast packer patches its internals
    assert "<5" in _requirement("mavsdk", extras["examples"])   # the 4.x API the examples use
    assert "matplotlib" in " ".join(extras["plot"])


def _third_party_imports() -> set[str]:
    names = set()
    stdlib = set(sys.stdlib_module_names)
    for path in (ROOT / "sitl").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in stdlib and n != "sitl"}


def test_every_third_party_import_is_declared():
    imported = _third_party_imports()
    assert imported <= set(IMPORTS), imported - set(IMPORTS)
    declared = {re.split(r"[<>=!~; ]", r)[0] for r in PROJECT["dependencies"]}
    for module in imported:
        where = IMPORTS[module]
        assert where in declared or where in PROJECT["optional-dependencies"] or \
            where == "pytest", (module, where)
