# rllabel: one command to set up and run the main job, one to set up and run the tests.
#   make demo   creates .venv if missing, then runs `rllabel demo` on the real data (../shared/data) or the
#               built-in synthetic scenes.
#   make test   creates .venv if missing, then runs the test suite.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: venv demo test bench clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# The CPU build of torch lies on this machine's disk; pin it first so nothing pulls a CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[test]"
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(VENV)/bin/rllabel demo

test: venv
	$(PY) -m pytest -q

bench: venv
	mkdir -p results && $(VENV)/bin/rllabel bench all --dataset nba --json results/bench.json

clean:
	rm -rf $(VENV) .pytest_cache
