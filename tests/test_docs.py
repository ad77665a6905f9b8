"""The README and docs/ stand alone and say what the code does.

- every shell snippet naming a `sitl …` command runs as shown (`--help` for the long-running
  `sitl run` and `sitl world`), and every `sitl …` mentioned inline exists with its options;
- the README's Python examples run against a live vehicle; its pytest example passes;
- docs/model.md's constants are those of every shipped vehicle file; docs/configuration.md
  names every key the loader accepts; docs/testing.md shows the example mission test verbatim;
- no file of the repository refers to development notes, tracker tickets, the source texts'
  file names or paths outside the repository.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from live_vehicle import ROOT, live_vehicle

DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [ROOT / "README.md", ROOT / "gcs_scripts" / "README.md", *DOCS]
LONG_RUNNING = {"run", "world"}     # these are checked with --help
BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _blocks(path: Path, kind: str) -> list[str]:
    return [body for info, body in BLOCK.findall(path.read_text()) if info == kind]


def _shell_commands() -> list[tuple[str, dict, list[str]]]:
    """(page, environment, words) of every `sitl` command line of the pages' sh blocks."""
    found = []
    for page in PAGES:
        for block in _blocks(page, "sh"):
            for line in block.splitlines():
                words = shlex.split(line, comments=True)
                env = {}
                while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
                    key, _, value = words.pop(0).partition("=")
                    env[key] = value
                if words and words[0] == "sitl":
                    found.append((page.name, env, words))
    return found


def _sitl(words: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if not k.startswith("PX4_")}
    return subprocess.run([sys.executable, "-m", "sitl", *words[1:]], capture_output=True,
                          text=True, cwd=cwd, env={**base, **env}, timeout=180)


def test_every_shell_snippet_runs_as_shown(tmp_path):
    commands = _shell_commands()
    assert len(commands) >= 25
    pages = {page for page, _, _ in commands}
    assert {"README.md", "cli.md", "swarms-and-clocks.md", "zenoh.md"} <= pages
    shutil.copytree(ROOT / "configs", tmp_path / "configs")
    helps: dict[str, str] = {}
    done = set()
    for page, env, words in commands:
        key = (tuple(sorted(env.items())), tuple(words))
        if key in done:
            continue
        done.add(key)
        sub = words[1]
        if sub in LONG_RUNNING:
            res = _sitl(words + ["--help"], tmp_path, env)
            assert res.returncode == 0, (page, words, res.stderr)
            for option in (w.split("=")[0] for w in words[2:] if w.startswith("-")):
                assert option in res.stdout, (page, words, option)
            helps[sub] = res.stdout
            continue
        res = _sitl(words, tmp_path, env)
        assert res.returncode == 0, (page, words, res.stdout, res.stderr)
        assert "Traceback" not in res.stderr, (page, words, res.stderr)
        for out in (w for k, w in enumerate(words) if k and words[k - 1] in ("--out", "--plot")):
            assert (tmp_path / out).stat().st_size > 0, (page, words, out)
    assert {"simulate", "plot", "check-config", "params", "run", "world"} <= \
        {w[1] for _, _, w in commands}


def test_every_inline_sitl_mention_exists_with_its_options():
    mentions = set()
    for page in PAGES:
        for snippet in re.findall(r"`(sitl [^`]*)`", page.read_text()):
            words = snippet.split()
            if len(words) > 1 and not words[1].startswith("-") and not words[1].isupper():
                mentions.add((words[1], tuple(w.split("=")[0] for w in words[2:]
                                              if w.startswith("--"))))
    assert len(mentions) >= 15
    helps: dict[str, str] = {}
    for sub, options in sorted(mentions):
        if sub not in helps:
            res = _sitl(["sitl", sub, "--help"], ROOT, {})
            assert res.returncode == 0, f"the docs show 'sitl {sub}', which the CLI lacks"
            helps[sub] = res.stdout
        for option in options:
            assert option in helps[sub], f"the docs show {option} for sitl {sub}"


def test_readme_fits_on_a_screen_and_indexes_every_page_of_docs():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    for page in DOCS:
        assert f"(docs/{page.name})" in readme, f"README's index lacks docs/{page.name}"
    assert "pip install \"sitl-quadcopter" in readme and "pipx install sitl-quadcopter" in readme


def test_every_relative_link_points_to_a_file():
    for page in [*PAGES, ROOT / "CHANGELOG.md"]:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" not in target:
                assert (page.parent / target).exists(), f"{page.name}: {target}"


# --- the README's Python examples ---------------------------------------------------------------
def _readme_python() -> dict[str, str]:
    blocks = _blocks(ROOT / "README.md", "python")
    out = {}
    for body in blocks:
        kind = "pytest" if "def test_" in body else "mavsdk" if "mavsdk" in body else "pymavlink"
        out[kind] = body
    assert set(out) == {"mavsdk", "pymavlink", "pytest"}, list(out)
    return out


def _run_example(source: str, vehicle, tmp_path: Path) -> subprocess.CompletedProcess:
    script = tmp_path / "example.py"
    script.write_text(source.replace("udpin://0.0.0.0:14540", vehicle.mavsdk_address)
                      .replace("udpin:0.0.0.0:14550", f"udpin:0.0.0.0:{vehicle.gcs_port}"))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)


@pytest.mark.parametrize("kind", ["mavsdk", "pymavlink"])
def test_readme_client_examples_fly_a_live_vehicle(kind, tmp_path):
    source = _readme_python()[kind]
    assert ("udpin://0.0.0.0:14540" if kind == "mavsdk" else "udpin:0.0.0.0:14550") in source
    with live_vehicle(speed_factor=5.0, instrumented=True) as v:
        res = _run_example(source, v, tmp_path)
        assert res.returncode == 0, (res.stdout, res.stderr)
        altitude = float(re.search(r"^at (\S+) m$", res.stdout, re.M).group(1))
        assert altitude >= 2.0, res.stdout      # both climb to 2 m at least
        texts = v.statustexts()
        assert texts.index("Armed") < texts.index("Mode: AUTO.TAKEOFF"), texts
        if kind == "mavsdk":   # it lands at the end; the pymavlink one stops during the climb
            assert "Mode: AUTO.LAND" in texts, texts
        else:
            assert v.truth().altitude_m > 1.5


def test_readme_pytest_example_passes(pytester):
    pytester.makepyfile(test_takeoff=_readme_python()["pytest"])
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def test_testing_page_shows_the_example_mission_test_verbatim():
    example = (ROOT / "examples" / "test_my_mission.py").read_text()
    assert example in _blocks(ROOT / "docs" / "testing.md", "python")


# --- docs/model.md and docs/configuration.md against the code ------------------------------------
def _model_constants() -> dict[str, dict[str, str]]:
    """{vehicle file stem: {key: value text}} from model.md's constants table."""
    lines = [ln for ln in (ROOT / "docs" / "model.md").read_text().splitlines()
             if ln.startswith("| `")]
    header = next(ln for ln in (ROOT / "docs" / "model.md").read_text().splitlines()
                  if ln.startswith("| key | symbol |"))
    stems = [c.strip() for c in header.strip("|").split("|")][2:5]
    table: dict[str, dict[str, str]] = {stem: {} for stem in stems}
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 7:
            for stem, value in zip(stems, cells[2:5]):
                table[stem][cells[0].strip("`")] = value
    return table


@pytest.mark.parametrize("folder", ["configs/vehicles", "sitl/presets"])
def test_model_page_states_the_constants_of_every_shipped_vehicle(folder):
    table = _model_constants()
    assert set(table) == {"seed_x", "seed_plus", "seed_plus_doc002"}
    for stem, constants in table.items():
        data = tomllib.loads((ROOT / folder / f"{stem}.toml").read_text())
        assert len(constants) >= 10
        for key, text in constants.items():
            value = data
            for part in key.split("."):
                value = value[part]
            if isinstance(value, str):
                assert value == text, (stem, key)
            else:
                expected = [float(v) for v in text.split(",")]
                got = value if isinstance(value, list) else [value]
                assert got == expected, (stem, key, got, expected)


def test_model_page_states_the_derived_values_and_our_hover_run():
    import math

    text = (ROOT / "docs" / "model.md").read_text()
    x = tomllib.loads((ROOT / "configs" / "vehicles" / "seed_x.toml").read_text())
    m, g, ct = x["mass"], x["gravity"], x["rotors"]["thrust_coefficient"]
    assert f"{math.sqrt(m * g / (4 * ct)):.5f} rad/s" in text
    assert f"{math.sqrt(2 * m * g / (4 * ct)):.3f} rad/s" in text
    for integrator in ("document", "rk4"):
        res = _sitl(["sitl", "simulate", "configs/scenarios/seed_hover.toml", "--integrator",
                     integrator], ROOT, {})
        values = dict(re.findall(r"^\s*(\w+) =\s+(\S+)$", res.stdout, flags=re.M))
        assert f"−{values['z'].lstrip('-')} m" in text, (integrator, values["z"])
        assert f"{values['yaw']} rad" in text and f"{values['wz']} rad/s" in text
        assert f"{float(values['vz']):.3e} m/s".replace("e-06", "e-6") in text


def test_shipped_presets_are_the_repositorys_vehicle_files():
    for preset in (ROOT / "sitl" / "presets").glob("*.toml"):
        assert not preset.is_symlink()
        assert preset.read_bytes() == (ROOT / "configs" / "vehicles" / preset.name).read_bytes()
    assert len(list((ROOT / "sitl" / "presets").glob("*.toml"))) == 3


def _keys(model: type, prefix: str = "") -> set[str]:
    from typing import get_args

    from pydantic import BaseModel

    keys = set()
    for name, field in model.model_fields.items():
        keys.add(name)
        for arg in (field.annotation, *get_args(field.annotation)):
            for inner in (arg, *get_args(arg)):
                if isinstance(inner, type) and issubclass(inner, BaseModel):
                    keys |= _keys(inner)
    return keys


def test_configuration_page_names_every_key_the_loader_accepts():
    from sitl.config.schema import ScenarioConfig, VehicleConfig

    text = (ROOT / "docs" / "configuration.md").read_text()
    keys = _keys(ScenarioConfig) | _keys(VehicleConfig)
    assert len(keys) > 60
    missing = [k for k in sorted(keys)
               if not re.search(rf"(`{k}`|^\[*{k}\]*\s*=|^\[\[?(\w+\.)?{k}\]\]?)", text, re.M)]
    assert not missing, missing


# --- nothing refers outside the repository ------------------------------------------------------
# the patterns are assembled from parts, so that this file does not match itself
FORBIDDEN = [
    re.compile(r"\b" + "iss" + r"ues?\b", re.I),                       # tracker references
    re.compile(r"\b" + "docu" + r"ment\s+00\d\b", re.I),               # "that text no. 0"
    re.compile(r"\b00[0-9]_[0-9a-f]{16}\b"),                           # the source texts' names
    re.compile(r"\b" + "contr" + r"act(\s+section|\.md)|-" + "contr" + "act", re.I),   # a spec
    re.compile(r"\.\./" + "shared|/wo" + "rk/|" + "se" + r"eds/", re.I),   # paths outside
    re.compile(r"architecture " + "no" + "tes", re.I),
]


def _tracked_text_files() -> list[Path]:
    names = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT,
                           check=True).stdout.split()
    out = []
    for name in names:
        path = ROOT / name
        if name.startswith("tests/golden/") or not path.is_file():
            continue   # the golden outputs are byte-frozen data
        try:
            path.read_text()
        except UnicodeDecodeError:
            continue
        out.append(path)
    return out


def test_no_file_refers_to_trackers_notes_or_paths_outside_the_repository():
    files = _tracked_text_files()
    assert len(files) > 150 and ROOT / "README.md" in files
    hits = []
    for path in files:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            hits += [f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
                     for p in FORBIDDEN if p.search(line)]
    assert not hits, "\n".join(hits)


def test_the_reference_check_catches_each_kind():
    for text in ("see " + "iss" + "ue 16", "Docu" + "ment 002's layout",
                 "000" + "_028cea4743611415.txt", "contr" + "act section 3.4",
                 "../" + "shared/docs", "the archi" + "tecture notes"):
        assert any(p.search(text) for p in FORBIDDEN), text
    for text in ("plus_doc002", "2_000_000 us", "integrator = \"document\""):
        assert not any(p.search(text) for p in FORBIDDEN), text


@pytest.mark.parametrize("page, marker", [("autopilot.md", "from sitl.api import Sim"),
                                          ("testing.md", "with live_vehicle(")])
def test_docs_python_snippets_run(page, marker):
    """The in-process API example and the live_vehicle example of the docs, as shown."""
    block = next(b for b in _blocks(ROOT / "docs" / page, "python") if marker in b)
    res = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True,
                         cwd=ROOT, timeout=180)
    assert res.returncode == 0, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    assert ("CommandResult" in res.stdout) if page == "autopilot.md" else \
        ("udpin://0.0.0.0:" in res.stdout and "Armed" not in res.stdout)
