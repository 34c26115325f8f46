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

.PHONY: install demo test test-slow lint format
install: $(VENV)/.installed

demo: $(VENV)/.installed  ## the main job on its built-in default
	$(PY) recipes/esr_o2o.py

test: $(VENV)/.installed  ## the default test suite
	$(PY) -m pytest -q -m "not slow" -n auto  # pytest-xdist: one worker per core

test-slow: $(VENV)/.installed
	$(PY) -m pytest -q -m slow -n auto

lint: $(VENV)/.installed  ## formatter and linter, as CI runs them
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .

format: $(VENV)/.installed
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .
