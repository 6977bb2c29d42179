# rllabel: one command to set up and run the main job, one to set up and run the tests.
#   make demo   creates .venv if missing, fetches the public data if rllabel finds none (`make data`), then
#               runs `rllabel demo` on it, or on the built-in synthetic scenes when it cannot be fetched.
#   make test   creates .venv if missing, then runs the test suite.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: venv data demo test bench clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# The CPU build of torch lies on this machine's disk; pin it first so nothing pulls a CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[test]"
	touch $@

venv: $(VENV)/.installed

# Quiet when rllabel already finds data ($$RLLABEL_DATA, ../shared/data or ~/.cache/rllabel); otherwise
# `rllabel data download` (pinned, checksummed), and if that fails one line saying why the demo goes synthetic.
data: venv
	@if [ -z "$$RLLABEL_DATA" ] && ! $(PY) -c "import sys; from rllabel.data import data_root; sys.exit(data_root() is None)"; then \
	  if ! err=$$($(VENV)/bin/rllabel data download all 2>&1 >/dev/null); then \
	    echo "make: the public data could not be fetched ($$(printf '%s\n' "$$err" | tail -n 1 | sed 's/^rllabel: error: //')); the demo runs on rllabel's built-in synthetic scenes" >&2; \
	  fi; \
	fi

demo: data
	$(VENV)/bin/rllabel demo

test: venv
	$(PY) -m pytest -q

bench: venv
	mkdir -p results && $(VENV)/bin/rllabel bench all --dataset nba --json results/bench.json

clean:
	rm -rf $(VENV) .pytest_cache
