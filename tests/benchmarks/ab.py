"""A/B of the benchmarks in one run: another work tree (A, e.g. a worktree of an older commit)
against this one (B), each bench_*.py script alternated A B B A, A B B A, ...

    python tests/benchmarks/ab.py OTHER_TREE [--scripts mavlink,swarm] [--rounds 2]

This machine's speed moves by tens of percent between runs, so only figures measured
alternately in one run compare.  Each tree runs its own scripts with its own interpreter
(`OTHER_TREE/.venv/bin/python`: run `make .venv/.installed-test` there first) in its own
directory.  The table gives every figure either tree reports (matched by name), the values
of each tree in run order ("-": that run did not report it), and for the figures every run
reports the ratio of the medians, oriented so that > 1 is better for B (figures with a "<="
target or in s, ms, us or MB are better lower).  A ratio below 0.95 is
marked.  Both trees' bytecode is written first (as an install has it), so that launch
figures compare start-up, not compiling.  The exit code is the number of script runs that
failed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from benchlib import compile_bytecode

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
LOWER_BETTER_UNITS = {"s", "ms", "us", "µs", "MB", "KiB"}
SCRIPT_TIMEOUT_S = 1200.0
WORSE = 0.95


def _run(tree: Path, script: str, out: Path) -> bool:
    """Run bench_<script>.py of tree with tree's interpreter; True if it wrote its figures."""
    python = tree / ".venv" / "bin" / "python"
    path = tree / "tests" / "benchmarks" / f"bench_{script}.py"
    if not path.exists():
        print(f"   {tree}: no {path.name}")
        return False
    print(f"   {tree.name}: {path.name}", flush=True)
    try:
        proc = subprocess.run([str(python), str(path), "--json", str(out)], cwd=tree,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                              timeout=SCRIPT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        print(f"   {tree.name}: {path.name} timed out")
        return False
    if proc.returncode != 0 or not out.exists():
        print(proc.stderr[-2000:])
        return False
    return True


def _figures(path: Path) -> dict[str, dict[str, Any]]:
    return {row["name"]: row for row in json.loads(path.read_text()).get("summary", [])
            if row.get("value") is not None}


def lower_is_better(row: dict[str, Any]) -> bool:
    """Is a smaller value of this figure the better one?"""
    if row.get("target") is not None:
        return row.get("op") == "<="
    return row.get("unit") in LOWER_BETTER_UNITS


def ratio(row: dict[str, Any], a: list[float], b: list[float]) -> float | None:
    """median(B) / median(A), inverted for lower-is-better figures: > 1 means B is better."""
    ma, mb = statistics.median(a), statistics.median(b)
    if ma == 0 or mb == 0:
        return None
    return ma / mb if lower_is_better(row) else mb / ma


def table(script: str, runs: dict[str, list[dict[str, dict[str, Any]]]]) -> list[str]:
    """Markdown rows of one script's figures: those every run reports with the ratio, then
    those only some runs report (a search that went further in one tree), without one."""
    lines = []
    every = runs["A"] + runs["B"]
    names = list(dict.fromkeys(n for r in runs["B"] + runs["A"] for n in r))
    fmt = lambda vs: " / ".join("-" if v is None else f"{v:.4g}" for v in vs)   # noqa: E731
    for name in names:
        row = next(r[name] for r in runs["B"] + runs["A"] if name in r)
        a = [r[name]["value"] if name in r else None for r in runs["A"]]
        b = [r[name]["value"] if name in r else None for r in runs["B"]]
        mark = ""
        if every and all(name in r for r in every) and runs["A"] and runs["B"]:
            q = ratio(row, a, b)
            mark = "" if q is None else (f"**{q:.2f}**" if q < WORSE else f"{q:.2f}")
        lines.append(f"| {script} | {name} ({row.get('unit', '')}) | {fmt(a)} | {fmt(b)} "
                     f"| {mark} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the A tree (with its own .venv)")
    ap.add_argument("--scripts", default="closed_loop,mavlink,swarm,zenoh",
                    help="comma-separated bench names (bench_<name>.py)")
    ap.add_argument("--rounds", type=int, default=2, help="A B B A blocks (default 2)")
    args = ap.parse_args(argv)
    trees = {"A": args.other.resolve(), "B": ROOT}
    for tree in trees.values():
        compile_bytecode(tree)
    failed = 0
    rows = ["| benchmark | figure | A | B | B vs A (> 1 better) |",
            "| --- | --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory(prefix="sitl-ab-") as tmp:
        for script in args.scripts.split(","):
            print(f"== {script}", flush=True)
            runs: dict[str, list[dict[str, dict[str, Any]]]] = {"A": [], "B": []}
            order = ["A", "B", "B", "A"] * args.rounds
            for k, tag in enumerate(order):
                out = Path(tmp) / f"{script}-{tag}-{k}.json"
                if _run(trees[tag], script, out):
                    runs[tag].append(_figures(out))
                else:
                    failed += 1
            rows += table(script, runs)
    print(f"\nA = {trees['A']}\nB = {trees['B']}\n")
    print("\n".join(rows))
    return failed


if __name__ == "__main__":
    raise SystemExit(main())
