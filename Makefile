# Only python3 and make are assumed. Every target sets up .venv itself.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: setup test test-slow test-all demo bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip "setuptools>=77"

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m pytest -q -m "not slow"

test-slow: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m pytest -q -m slow

test-all: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m pytest -q

demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m ornurse.demo

bench: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info
