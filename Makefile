# The two commands of the README: both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Run the suite on both cores unless told otherwise.
PYTEST_ARGS ?= -n 2 --dist loadgroup
# An editable install is announced by setuptools with a notice (a UserWarning) that tells a
# user nothing: keep the install quiet; real errors still fail the command.
PIP_INSTALL := PYTHONWARNINGS=ignore::UserWarning $(BIN)/python -m pip install -q

.PHONY: run test bench mutants clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# make run: the package with what the README's next steps use (MAVSDK for the example
# scripts, pytest for the fixture, matplotlib for --plot); the distribution was once called
# "sitl": drop an old install of it
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	-@$(BIN)/python -m pip uninstall -q -y sitl >/dev/null 2>&1
	$(PIP_INSTALL) -e '.[plot,examples]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	-@$(BIN)/python -m pip uninstall -q -y sitl >/dev/null 2>&1
	$(PIP_INSTALL) -e '.[test,plot,examples]'
	touch $@ $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/sitl run -v

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest $(PYTEST_ARGS) tests

bench: $(VENV)/.installed-test
	$(BIN)/python tests/benchmarks/run_all.py

$(VENV)/.installed-mutants: pyproject.toml $(VENV)/.installed-test
	$(PIP_INSTALL) -e '.[test,plot,examples,mutants]'
	touch $@

# mutation testing of the pure-logic modules (not part of make test): one worker, module by
# module; the table and the surviving mutants on stdout
mutants: $(VENV)/.installed-mutants
	$(BIN)/python tests/benchmarks/mutants.py

clean:
	rm -rf $(VENV) build *.egg-info .mutants
