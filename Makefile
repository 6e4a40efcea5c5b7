# Set-up is two commands: `make demo` runs the main job (a whole exploration mission), `make test` runs the tests.
# Each creates .venv with python3 and installs the project into it first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	$(BIN)/python -m mbot.tools.warm_cache  # numba compiles the mission's kernels once, here, not in the demo
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m mbot.cli mission --out out/mission

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) out
