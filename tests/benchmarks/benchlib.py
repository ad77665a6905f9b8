"""Shared helpers of the bench_*.py scripts (not a benchmark itself: run_all.py runs bench_*.py).

Every figure is printed as one line with its target (if it has one) and a clear "MISSED by X"
when below it, and collected as a row {name, value, unit, target, op, met} under "summary" in
the script's JSON file, from which run_all.py builds the Performance table of docs/performance.md.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any


def machine_info() -> dict[str, Any]:
    return {"platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S %z")}


def compile_bytecode(tree: Path) -> None:
    """Write the bytecode of tree's sitl package, as pip does for an installed package, so that
    launch figures time start-up and not Python compiling every module from source: an
    editable install caches bytecode on first import, but not where PYTHONDONTWRITEBYTECODE
    is set (as in some sandboxes and CI images); a .pyc written here is read either way."""
    import compileall

    compileall.compile_dir(str(tree / "sitl"), quiet=1)


def fmt(value: float) -> str:
    """A figure, compactly: 3 significant digits, thousands separators, exponents past 1e5."""
    if value == 0 or 0.01 <= abs(value) < 1e5:
        return f"{value:.3g}" if abs(value) < 10 else f"{value:,.1f}".rstrip("0").rstrip(".")
    return f"{value:.3g}"


class Figures:
    """Collects, prints and saves one script's figures."""

    def __init__(self, benchmark: str) -> None:
        self.benchmark = benchmark
        self.rows: list[dict[str, Any]] = []

    def add(self, name: str, value: float | None, unit: str = "", *,
            target: float | None = None, op: str = ">=", note: str = "") -> dict[str, Any]:
        """Print `name: value unit (target op T)` and record it; op is ">=" or "<="."""
        met = None
        if value is not None and target is not None:
            met = value >= target if op == ">=" else value <= target
        text = "n/a" if value is None else f"{fmt(value)}{(' ' + unit) if unit else ''}"
        line = f"{name}: {text}"
        if target is not None:
            line += f"  (target {op} {fmt(target)})"
            if value is None:
                line += "  MISSED (no figure)"
            elif not met:
                gap = abs(target - value)
                line += f"  MISSED by {fmt(gap)}{(' ' + unit) if unit else ''}"
                if target:
                    line += f" ({100 * gap / abs(target):.0f} %)"
        if note:
            line += f"  [{note}]"
        print(line, flush=True)
        row = {"name": name, "value": value, "unit": unit, "target": target, "op": op,
               "met": met, "note": note}
        self.rows.append(row)
        return row

    def write(self, path: str | Path, **extra: Any) -> None:
        data = {"benchmark": self.benchmark, **extra, "summary": self.rows,
                "machine": machine_info()}
        Path(path).write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {path}", file=sys.stderr)
