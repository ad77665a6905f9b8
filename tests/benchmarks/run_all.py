"""Run every bench_*.py script of this folder (`make bench`), then tabulate all their figures.

    python tests/benchmarks/run_all.py [extra arguments passed to every script]

Each script runs in its own process with this interpreter, in the current directory, writing
its figures to bench_<name>.json there.  At the end: a markdown table of every figure of every
JSON file (measured, target, met; for docs/performance.md) and bench_results.json
with all of them plus the machine (platform, CPUs, Python, date) and the wall times.  The whole
run is bounded by BUDGET_S.  The exit code is the number of scripts that failed (0: all fine);
a figure missing its target is reported, not a failure.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from benchlib import fmt, machine_info  # noqa: E402

BUDGET_S = 600.0
RESULTS = "bench_results.json"


def _cell(value: float | None, unit: str) -> str:
    return "n/a" if value is None else f"{fmt(value)} {unit}".strip()


def table(results: dict[str, dict[str, Any]]) -> str:
    lines = ["| benchmark | figure | measured | target | met |", "| --- | --- | --- | --- | --- |"]
    for name, data in results.items():
        for row in data.get("summary", []):
            target = ("" if row["target"] is None
                      else f"{row['op']} {_cell(row['target'], row['unit'])}")
            met = {True: "yes", False: "**MISSED**", None: ""}[row["met"]]
            figure = row["name"] + (f" ({row['note']})" if row.get("note") else "")
            lines.append(f"| {name} | {figure} | {_cell(row['value'], row['unit'])} | {target} "
                         f"| {met} |")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    if not scripts:
        print(f"no bench_*.py in {HERE}")
        return 1
    start = time.monotonic()
    failed = 0
    runs: dict[str, dict[str, Any]] = {}
    for script in scripts:
        name = script.stem.removeprefix("bench_")
        out = Path(f"{script.stem}.json")
        out.unlink(missing_ok=True)
        left = BUDGET_S - (time.monotonic() - start)
        print(f"== {script.name}", flush=True)
        t0 = time.monotonic()
        try:
            proc = subprocess.run([sys.executable, str(script), "--json", str(out), *argv],
                                  stderr=subprocess.PIPE, text=True, timeout=max(1.0, left))
            code, err = proc.returncode, proc.stderr
        except subprocess.TimeoutExpired as exc:
            code, err = -1, f"timed out: the whole run is limited to {BUDGET_S:.0f} s\n" + (
                exc.stderr.decode() if isinstance(exc.stderr, bytes) else exc.stderr or "")
        wall = time.monotonic() - t0
        run: dict[str, Any] = {"exit_code": code, "wall_s": round(wall, 1)}
        if code != 0:
            failed += 1
            sys.stdout.write(err[-4000:])
            print(f"== {script.name} FAILED (exit code {code})")
        if out.exists():
            run["results"] = json.loads(out.read_text())
        runs[name] = run
        print(f"== {script.name}: {wall:.1f} s", flush=True)
    total = time.monotonic() - start
    results = {k: v.get("results", {}) for k, v in runs.items()}
    print(f"\n## Performance ({machine_info()['date']}, {total:.0f} s in all)\n")
    print(table(results))
    missed = [f"{k}: {r['name']}" for k, d in results.items() for r in d.get("summary", [])
              if r["met"] is False]
    print(f"\n{len(missed)} figure(s) below target" + (":\n  " + "\n  ".join(missed)
                                                       if missed else ""))
    combined = {"machine": machine_info(), "total_wall_s": round(total, 1),
                "failed_scripts": failed, "benchmarks": runs}
    Path(RESULTS).write_text(json.dumps(combined, indent=2) + "\n")
    print(f"wrote {RESULTS}; {failed} script(s) failed")
    return failed


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
