"""Run every bench_*.py script of this folder (`make bench`) and print their output.

    python tests/benchmarks/run_all.py [extra arguments passed to every script]

Each script runs in its own process with this interpreter, in the current directory (so their
JSON files land there).  The exit code is the number of scripts that failed (0: all fine).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    if not scripts:
        print(f"no bench_*.py in {HERE}")
        return 1
    failed = 0
    for script in scripts:
        print(f"== {script.name}", flush=True)
        proc = subprocess.run([sys.executable, str(script), *argv], capture_output=True,
                              text=True)
        sys.stdout.write(proc.stdout)
        if proc.returncode != 0:
            failed += 1
            sys.stdout.write(proc.stderr)
            print(f"== {script.name} FAILED (exit code {proc.returncode})")
        sys.stdout.flush()
    return failed


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
