# Two commands on a fresh machine with Python 3.11 and make:
#   make run   - create .venv, install, run the main job (online identification on flocking)
#   make test  - same install, then the whole test suite
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# Compiled code is built at install time, never at first use: the native solver library
# (setup.py; rebuilt here only when its sources change after the pip install) and the numba
# caches of the env kernels (envs/__pycache__, inside the checkout).
NATIVE_STAMP := $(VENV)/.native-stamp
NUMBA_STAMP  := $(VENV)/.numba-stamp

.PHONY: run test lint bench clean install

install: $(STAMP) $(NATIVE_STAMP) $(NUMBA_STAMP)

$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade --quiet pip
	# CPU torch first: a bare torch requirement would fetch a multi-GB CUDA build.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[test,eval,rl]"
	# The rl extra must leave the CPU torch in place (docs/rl.md): fail loudly if it did not.
	$(BIN)/python -c "import torch; assert torch.__version__.startswith('2.13.0'), torch.__version__"
	$(BIN)/python -m pip check
	touch $(STAMP)

$(NATIVE_STAMP): $(STAMP) setup.py identifier/native_build.py $(wildcard identifier/csrc/*)
	$(BIN)/python identifier/native_build.py --if-stale
	touch $(NATIVE_STAMP)

$(NUMBA_STAMP): $(STAMP) $(wildcard envs/*.py)
	$(BIN)/python scripts/warm_caches.py
	touch $(NUMBA_STAMP)

run: install
	$(BIN)/swarmgraph train

test: install
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

bench: install
	$(BIN)/python benchmarks/env_step.py
	$(BIN)/python benchmarks/solver.py

clean:
	rm -rf $(VENV) runs .pytest_cache build identifier/_native*.so
