"""The house rules that keep the code easy to change, checked on the source itself.

Packages form a DAG in the layer order of docs/architecture.md: a module may import its own
package and any package of a lower layer, never one above (imports inside functions and under
TYPE_CHECKING count too).  Modules stay small and functions fit a screen."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SITL = ROOT / "sitl"
# lowest first; the same list, with what each owns, is in docs/architecture.md
LAYERS = ["physics", "config", "sensors", "autopilot", "engine", "output", "links", "world",
          "api", "testing", "app"]
TOP_LEVEL = {"__init__": 0, "extras": 0, "__main__": len(LAYERS), "presets": 0}
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 80


def _package(module: str) -> str:
    """'sitl.engine.loop' -> 'engine'; 'sitl.api' -> 'api'."""
    return module.split(".")[1]


def _layer(package: str) -> int:
    if package in LAYERS:
        return LAYERS.index(package)
    return TOP_LEVEL[package]


def _sitl_imports(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """(line, module) of every import of a sitl module in the file."""
    tree = ast.parse(path.read_text(), str(path))
    parts = path.relative_to(root).with_suffix("").parts
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("sitl.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:   # relative: resolve against the file's package
                base = ".".join(parts[: len(parts) - node.level])
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module or ""
            if name.startswith("sitl."):
                out.append((node.lineno, name))
    return out


SOURCES = sorted(SITL.rglob("*.py"))


def test_every_package_has_a_layer():
    packages = {p.relative_to(SITL).parts[0].removesuffix(".py") for p in SOURCES}
    assert packages <= set(LAYERS) | set(TOP_LEVEL), packages - set(LAYERS) - set(TOP_LEVEL)


def _violations(path: Path, root: Path = ROOT) -> list[str]:
    own = path.relative_to(root / "sitl").parts[0].removesuffix(".py")
    return [f"line {line}: {module}" for line, module in _sitl_imports(path, root)
            if _package(module) != own and _layer(_package(module)) >= _layer(own)]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_a_package_above_its_own(path):
    bad = _violations(path)
    assert not bad, f"{path.relative_to(ROOT)} imports upwards or sideways: {bad}"


def test_the_rule_catches_upward_sideways_and_relative_imports(tmp_path):
    engine = tmp_path / "sitl" / "engine"
    engine.mkdir(parents=True)
    bad = engine / "bad.py"
    bad.write_text("from typing import TYPE_CHECKING\nimport sitl.physics.state\n"
                   "from sitl.engine import port\nfrom ..links import control\n"
                   "if TYPE_CHECKING:\n    from sitl.app.runtime import Runtime\n"
                   "def f():\n    import sitl.output.plot\n")
    assert _violations(bad, tmp_path) == ["line 4: sitl.links", "line 6: sitl.app.runtime",
                                          "line 8: sitl.output.plot"]


@pytest.mark.parametrize("path", SOURCES + sorted((ROOT / "gcs_scripts").glob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_modules_are_small_and_functions_fit_a_screen(path):
    src = path.read_text()
    assert src.count("\n") <= MAX_FILE_LINES, f"{path.name}: {src.count(chr(10))} lines"
    long = [f"{n.name} ({n.end_lineno - n.lineno + 1} lines)" for n in ast.walk(ast.parse(src))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{path.name}: {long}"
