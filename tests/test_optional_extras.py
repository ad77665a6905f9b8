"""A missing optional dependency (the plot and examples extras) is one error line naming the
install command, exit code 2, never a traceback.  The package is hidden by a stand-in that
fails to import, first on PYTHONPATH, as in an environment without it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from live_vehicle import ROOT

HOVER = ROOT / "configs" / "scenarios" / "seed_hover.toml"


def _without(package: str, tmp_path, *args: str) -> subprocess.CompletedProcess:
    fake = tmp_path / "hide" / package
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(
        f"raise ModuleNotFoundError(\"No module named '{package}'\", name='{package}')\n")
    path = os.pathsep.join([str(tmp_path / "hide"), os.environ.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": path}, timeout=120)


def _one_error_line(res: subprocess.CompletedProcess, *words: str) -> str:
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert all(w in lines[0] for w in words), lines[0]
    return lines[0]


def test_simulate_plot_without_matplotlib(tmp_path):
    res = _without("matplotlib", tmp_path, "-m", "sitl", "simulate", str(HOVER), "--plot",
                   str(tmp_path / "hover.png"))
    _one_error_line(res, "matplotlib", "pip install 'sitl-quadcopter[plot]'")
    assert not (tmp_path / "hover.png").exists() and res.stdout == ""


def test_plot_command_without_matplotlib(tmp_path):
    csv = tmp_path / "run.csv"
    subprocess.run([sys.executable, "-m", "sitl", "simulate", str(HOVER), "--out", str(csv)],
                   check=True, capture_output=True, timeout=120)
    res = _without("matplotlib", tmp_path, "-m", "sitl", "plot", str(csv))
    _one_error_line(res, "sitl plot: error:", "pip install 'sitl-quadcopter[plot]'")


@pytest.mark.parametrize("script", ["mavsdk_takeoff_land.py", "mavsdk_mission.py"])
def test_mavsdk_example_without_mavsdk(tmp_path, script):
    res = _without("mavsdk", tmp_path, str(ROOT / "gcs_scripts" / script))
    _one_error_line(res, "mavsdk", "pip install 'sitl-quadcopter[examples]'")
