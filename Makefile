# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= disable
export OMP_NUM_THREADS ?= 2

$(VENV)/.installed: pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[all,test,dev]'
	touch $@

.PHONY: install demo test test-slow test-slurm lint format
install: $(VENV)/.installed

demo: $(VENV)/.installed  ## the main job on its built-in default
	$(PY) recipes/esr_o2o.py

test: $(VENV)/.installed  ## the default test suite
	$(PY) -m pytest -q -m "not slow and not slurm" -n auto  # pytest-xdist: one worker per core

test-slow: $(VENV)/.installed
	$(PY) -m pytest -q -m "slow and not slurm" -n auto

test-slurm: $(VENV)/.installed  ## grids on a real SLURM cluster: bash .ci/slurm/cluster.sh start first (docs/grids.md)
	$(PY) -m pytest -q -m slurm tests/slurm  # one process: the tests share the cluster's two CPUs

lint: $(VENV)/.installed  ## formatter and linter, as CI runs them
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .

format: $(VENV)/.installed
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .
