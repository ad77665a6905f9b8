"""Behaviour kept exactly: every golden case's output has the bytes recorded in hashes.json.

A failing case means a change altered what the simulator computes.  If that was the intent,
record anew with `python tests/golden/cases.py --write` and say why in the commit; to see the
difference, `--out DIR` on the old and the new tree and diff the files."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import cases  # noqa: E402

RECORDED = json.loads(cases.HASHES.read_text())


def test_every_case_is_recorded():
    assert sorted(RECORDED) == sorted(cases.CASES)


@pytest.mark.parametrize("name", sorted(cases.CASES))
def test_golden_output_is_byte_identical(name):
    data = cases.CASES[name]()
    assert len(data) > 100_000          # a run that stopped early is not a pass
    assert cases.digest(data) == RECORDED[name], f"{name}: output changed"


def test_golden_output_does_not_depend_on_the_cpus_blas_kernels():
    """The recorded bytes hold on any machine: a closed-loop flight run with OpenBLAS's oldest
    x86-64 kernels (another CPU's last bits in any LAPACK/BLAS result) gives the same output.
    (The mixer's pseudo-inverse once came from LAPACK's SVD, and every flight differed in its
    last bits from one CPU to the next.)"""
    import os
    import subprocess

    code = ("import sys; sys.path.insert(0, 'tests/golden'); import cases; "
            "print(cases.digest(cases.CASES['simulate_closed_loop_rk4']()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=cases.ROOT,
                         env={**os.environ, "OPENBLAS_CORETYPE": "Prescott"})
    assert out.stdout.strip() == RECORDED["simulate_closed_loop_rk4"]
