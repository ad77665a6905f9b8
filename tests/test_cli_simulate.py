"""`sitl simulate SCENARIO.toml [--out FILE.csv] [--plot FILE.png] [--integrator NAME]`."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reference_model import REPO, SEED_HOVER
from sitl.config import load_scenario
from sitl.output.csvlog import read_csv
from sitl.physics.bodies import Integrator
from sitl.engine.openloop import run_open_loop

HEADER = "t,x,y,z,vx,vy,vz,roll,pitch,yaw,wx,wy,wz"


def _sitl(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "sitl", *args], cwd=cwd, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc


@pytest.fixture(scope="module")
def hover_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    csv, png = out / "hover.csv", out / "hover.png"
    proc = _sitl("simulate", "configs/scenarios/seed_hover.toml", "--out", str(csv),
                 "--plot", str(png))
    return proc, csv, png


def test_csv_header_rows_and_values(hover_run):
    _proc, csv, _png = hover_run
    lines = csv.read_text().splitlines()
    assert lines[0] == HEADER
    assert len(lines) == 1 + 10001
    columns, rows = read_csv(csv)
    assert ",".join(columns) == HEADER
    assert rows.shape == (10001, 13)
    assert rows[0, 0] == 0.0
    np.testing.assert_allclose(rows[:, 0], np.arange(10001) * 1e-3, rtol=0, atol=1e-12)
    # t = 0 is the initial condition, exactly as the scenario gives it
    np.testing.assert_array_equal(rows[0, 1:], [0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0.5])
    # the CSV is the run itself, at full precision
    np.testing.assert_array_equal(rows, run_open_loop(load_scenario(SEED_HOVER)))


def test_plot_is_a_non_empty_png(hover_run):
    proc, _csv, png = hover_run
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000
    assert "wrote plot" in proc.stdout


def test_integrator_override(tmp_path):
    csv = tmp_path / "rk4.csv"
    _sitl("simulate", "configs/scenarios/seed_hover.toml", "--integrator", "rk4", "--out", str(csv))
    _cols, rows = read_csv(csv)
    scenario = load_scenario(SEED_HOVER)
    np.testing.assert_array_equal(rows, run_open_loop(scenario, Integrator.RK4))
    document = run_open_loop(scenario, Integrator.DOCUMENT)
    assert not np.array_equal(rows[:, 1:7], document[:, 1:7])   # it is another scheme


def test_without_out_prints_the_final_state():
    proc = _sitl("simulate", "configs/scenarios/seed_hover.toml")
    values = dict(re.findall(r"^\s*(\w+) =\s+(\S+)$", proc.stdout, flags=re.M))
    assert set(HEADER.split(",")) <= set(values)
    assert float(values["t"]) == 10.0
    assert values["z"].startswith("-0.99995")
    assert abs(float(values["yaw"]) - 5.0) < 1e-9
    assert abs(float(values["wz"]) - 0.5) < 1e-9
    assert "document" in proc.stdout and "seed_x" in proc.stdout
