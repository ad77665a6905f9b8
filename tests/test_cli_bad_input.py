"""Every `sitl` command given bad arguments exits 2 with one clear line, never a traceback.

Each case runs the real command line (`python -m sitl ...`) in a subprocess.  `{d}` in a case is
a directory with the broken files below; `{ports}` is a set of free ports, so that a `run` that
wrongly started would not collide with anything.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from live_vehicle import ROOT, free_udp_ports

VEHICLE = ROOT / "configs" / "vehicles" / "seed_x.toml"
HOVER = (ROOT / "configs" / "scenarios" / "seed_hover.toml").read_text().replace(
    '"../vehicles/seed_x.toml"', f'"{VEHICLE}"').replace("duration = 10.0", "duration = 0.05")
TLOG_SCENARIO = ROOT / "configs" / "scenarios" / "takeoff_hold_land.toml"

FILES = {
    "bad.toml": "mass = [\n",
    "unknown.toml": HOVER.replace("[run]\n", "[run]\nspeed = 3\n"),
    "nan.toml": HOVER.replace("dt = 0.001", "dt = nan"),
    "inf_vehicle.toml": VEHICLE.read_text().replace("mass = 1.4 ", "mass = inf "),
    "negative_vehicle.toml": VEHICLE.read_text().replace("mass = 1.4 ", "mass = -1.4 "),
    "hover.toml": HOVER,
    "empty.csv": "t,x,y,z\n",
    "text.csv": "t,x,y,z\nzero,one,two,three\n",
    "binary.csv": "\x00\x01\x02\x7f",
    "nolocal.tlog": "not a telemetry log at all\n",
    "columns.csv": "a,b\n1,2\n",
}

# id -> (arguments, words the one error line must contain)
CASES = {
    # --- sitl run: numbers, ports, files
    "run_speed_negative": ("run --speed-factor -1", ["--speed-factor", "> 0"]),
    "run_speed_nan": ("run --speed-factor nan", ["--speed-factor", "'nan'"]),
    "run_speed_inf": ("run --speed-factor inf", ["--speed-factor", "finite"]),
    "run_speed_tiny": ("run --speed-factor 1e-9", ["--speed-factor", ">= 0.01"]),
    "run_speed_text": ("run --speed-factor fast", ["--speed-factor", "'fast'"]),
    "run_duration_nan": ("run --duration nan", ["--duration", "'nan'"]),
    "run_duration_zero": ("run --duration 0", ["--duration", "> 0"]),
    "run_duration_huge": ("run --duration 1e400", ["--duration", "finite"]),
    "run_truth_rate_negative": ("run --truth-rate -5", ["--truth-rate", "> 0"]),
    "run_count_zero": ("run --count 0", ["--count", ">= 1"]),
    "run_count_float": ("run --count 2.5", ["--count", "whole number"]),
    "run_count_too_many": ("run --count 300 {ports}", ["system id", "250"]),
    "run_instance_negative": ("run --instance -3", ["--instance", ">= 0"]),
    "run_instance_too_high": ("run --instance 250 {ports}", ["system id", "251"]),
    "run_port_zero": ("run --gcs-port 0", ["--gcs-port", "1..65535"]),
    "run_port_huge": ("run --api-port-base 70000", ["--api-port-base", "1..65535"]),
    "run_port_text": ("run --gcs-local-base http", ["--gcs-local-base", "'http'"]),
    "run_port_overflow": ("run --api-port-base 65535 --count 2", ["--api-port-base", "65536"]),
    "run_control_port_bad": ("run --control-port -1", ["--control-port", "1..65535"]),
    "run_link_unknown": ("run --link serial:/dev/ttyS0 {ports}", ["serial:/dev/ttyS0", "udpin"]),
    "run_link_port": ("run --link udpout:127.0.0.1:99999 {ports}", ["99999", "1..65535"]),
    "run_home_nan": ("run --home nan,8.5,488", ["--home", "LAT,LON"]),
    "run_home_range": ("run --home 91,8.5,488", ["--home", "-90<=LAT<=90"]),
    "run_home_short": ("run --home 47.3,8.5", ["--home", "LAT,LON,ALT_AMSL"]),
    "run_bind_bad": ("run --bind 999.0.0.1 {ports}", ["999.0.0.1"]),
    "run_lockstep_no_port": ("run --lockstep {ports}", ["--lockstep", "--control-port"]),
    "run_no_mavlink_no_bus": ("run --no-mavlink {ports}", ["--no-mavlink", "Zenoh bus"]),
    "run_no_mavlink_link": ("run --no-mavlink --zenoh-connect tcp/127.0.0.1:9 --link "
                            "udpout:127.0.0.1:5000", ["--no-mavlink", "--link"]),
    "run_no_mavlink_processes": ("run --no-mavlink --processes 2 --count 4", ["--processes",
                                                                            "--zenoh"]),
    "run_free_and_lockstep": ("run --free-run --lockstep", ["not allowed with"]),
    "run_config_missing": ("run --config {d}/missing.toml {ports}", ["missing.toml",
                                                                      "not found"]),
    "run_config_dir": ("run --config {d} {ports}", ["Is a directory"]),
    "run_config_bad_toml": ("run --config {d}/bad.toml {ports}", ["bad.toml", "not valid TOML"]),
    "run_config_unknown_key": ("run --config {d}/unknown.toml {ports}", ["run.speed",
                                                                         "unknown key"]),
    "run_config_open_loop": ("run --config {d}/hover.toml {ports}", ["input", "simulate"]),
    "run_truth_log_dir": ("run --truth-log {d} {ports}", ["--truth-log", "is a directory"]),
    "run_unknown_option": ("run --sped 3 {ports}", ["unrecognized arguments", "--sped"]),
    # --- sitl simulate
    "simulate_missing": ("simulate {d}/missing.toml", ["missing.toml", "not found"]),
    "simulate_dir": ("simulate {d}", ["Is a directory"]),
    "simulate_bad_toml": ("simulate {d}/bad.toml", ["not valid TOML"]),
    "simulate_unknown_key": ("simulate {d}/unknown.toml", ["run.speed", "allowed keys"]),
    "simulate_nan_value": ("simulate {d}/nan.toml", ["run.dt"]),
    "simulate_speed_nan": ("simulate {d}/hover.toml --speed-factor nan", ["--speed-factor"]),
    "simulate_bad_integrator": ("simulate {d}/hover.toml --integrator euler", ["--integrator",
                                                                                "rk4"]),
    "simulate_out_dir": ("simulate {d}/hover.toml --out {d}", ["--out", "is a directory"]),
    "simulate_out_no_dir": ("simulate {d}/hover.toml --out {d}/no/such/out.csv",
                            ["--out", "does not exist"]),
    "simulate_out_full_disk": ("simulate {d}/hover.toml --out /dev/full", ["No space left"]),
    "simulate_plot_no_dir": ("simulate {d}/hover.toml --plot {d}/no/x.png", ["--plot",
                                                                              "does not exist"]),
    "simulate_no_file": ("simulate", ["required", "scenario"]),
    # --- sitl plot
    "plot_missing": ("plot {d}/missing.tlog", ["missing.tlog", "not found"]),
    "plot_dir": ("plot {d}", ["is a directory"]),
    "plot_empty_csv": ("plot {d}/empty.csv", ["empty.csv", "no rows"]),
    "plot_text_csv": ("plot {d}/text.csv", ["text.csv", "not a CSV of numbers"]),
    "plot_binary_csv": ("plot {d}/binary.csv", ["binary.csv"]),
    "plot_wrong_columns": ("plot {d}/columns.csv", ["columns.csv", "t, x, y, z"]),
    "plot_garbage_tlog": ("plot {d}/nolocal.tlog", ["nolocal.tlog", "LOCAL_POSITION_NED"]),
    "plot_out_dir": ("plot {d}/empty.csv --out {d}", ["--out", "is a directory"]),
    # --- sitl check-config
    "check_missing": ("check-config {d}/missing.toml", ["missing.toml", "not found"]),
    "check_dir": ("check-config {d}", ["Is a directory"]),
    "check_bad_toml": ("check-config {d}/bad.toml", ["not valid TOML"]),
    "check_unknown_key": ("check-config {d}/unknown.toml", ["run.speed", "unknown key"]),
    "check_inf_value": ("check-config {d}/inf_vehicle.toml", ["mass"]),
    "check_negative_value": ("check-config {d}/negative_vehicle.toml", ["mass",
                                                                         "greater than 0"]),
    # --- sitl world
    "world_sync_zero": ("world --sync-periods 0", ["sync periods", "1..250"]),
    "world_sync_long": ("world --sync-periods 251", ["sync periods", "1000000 us"]),
    # --- the command itself
    "no_command": ("", ["required", "command"]),
    "unknown_command": ("fly", ["invalid choice", "'fly'"]),
    "params_extra": ("params --all", ["unrecognized arguments"]),
}


@pytest.fixture(scope="module")
def broken(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("bad_input")
    for name, text in FILES.items():
        (d / name).write_text(text)
    return d


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_input_exits_2_with_one_line(case, broken):
    args, words = CASES[case]
    api, api_local, gcs, gcs_local = free_udp_ports(4)
    ports = (f"--api-port-base {api} --api-local-base {api_local} --gcs-port {gcs} "
             f"--gcs-local-base {gcs_local}")
    argv = args.format(d=broken, ports=ports).split()
    res = subprocess.run([sys.executable, "-m", "sitl", *argv], capture_output=True, text=True,
                         cwd=broken, timeout=120)
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and "Warning" not in res.stderr, res.stderr
    lines = [line for line in res.stderr.splitlines() if not line.startswith("hint:")]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("sitl") and "error: " in lines[0], lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert res.stdout == ""


def test_log_dir_is_created_when_missing(tmp_path):
    logs = tmp_path / "new" / "logs"
    api, api_local, gcs, gcs_local = free_udp_ports(4)
    res = subprocess.run([sys.executable, "-m", "sitl", "run", "--free-run", "--duration", "0.3",
                          "--log", str(logs), "--api-port-base", str(api), "--api-local-base",
                          str(api_local), "--gcs-port", str(gcs), "--gcs-local-base",
                          str(gcs_local)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    assert (logs / "vehicle1.tlog").stat().st_size > 1000
