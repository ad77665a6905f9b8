"""The CLI explains itself and check-config reports (the docs' commands: test_docs.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

import sitl
from flight_helpers import ROOT

CONFIGS = sorted((ROOT / "configs").rglob("*.toml"))


def _sitl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_check_config_prints_resolved_values_of_every_shipped_config(path):
    res = _sitl("check-config", str(path))
    assert res.returncode == 0, res.stderr
    assert "valid" in res.stdout and "kg" in res.stdout and "hover" in res.stdout


def test_check_config_on_a_broken_file_is_one_error_and_a_hint(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('mass = 1.4\ninertia = [0.02, 0.02]\n[rotors]\nlayout = "x"\n'
                   'arm_length = 0.2\nthrust_coefficient = 1e-5\ntorque_coefficient = 1e-7\n')
    res = _sitl("check-config", str(bad))
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 2 and "inertia" in lines[0] and str(bad) in lines[0]
    assert lines[1].startswith("hint:") and "Traceback" not in res.stderr


def test_help_lists_options_with_defaults_and_version():
    res = _sitl("run", "--help")
    assert "--api-port-base" in res.stdout and "(default: 14540)" in res.stdout
    assert "$PX4_SIM_SPEED_FACTOR if set, else 1.0" in " ".join(res.stdout.split())
    assert _sitl("--version").stdout == f"sitl-quadcopter {sitl.__version__}\n"
    assert "check-config" in _sitl("--help").stdout


def test_parameter_reference_is_generated_from_the_definitions():
    from sitl.autopilot.param_doc import parameter_reference
    from sitl.autopilot.parameters import definitions

    text = (ROOT / "docs" / "parameters.md").read_text()
    assert text == parameter_reference(), "docs/parameters.md is stale: sitl params > it"
    for name in definitions():
        assert f"`{name}`" in text


def test_progress_bar_on_a_terminal_only():
    import os
    import pty

    leader, follower = pty.openpty()
    scenario = str(ROOT / "configs" / "scenarios" / "seed_hover.toml")
    proc = subprocess.run([sys.executable, "-m", "sitl", "simulate", scenario],
                          stdout=subprocess.PIPE, stderr=follower, cwd=ROOT, timeout=60)
    os.close(follower)
    shown = os.read(leader, 65536).decode()
    os.close(leader)
    assert proc.returncode == 0 and "100.0 %" in shown and "[" in shown
    quiet = _sitl("simulate", scenario)            # stderr is a pipe: no progress bar
    assert quiet.returncode == 0 and quiet.stderr == ""
