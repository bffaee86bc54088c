# Every target creates .venv from constraints.txt on first use: a fresh machine needs only python3.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
export NUMBA_CACHE_DIR ?= $(CURDIR)/.venv/numba-cache
export VTK_DEFAULT_OPENGL_WINDOW ?= vtkEGLRenderWindow
# pymeshlab bundles an old libtbb that numba rejects with a warning; prefer OpenMP
export NUMBA_THREADING_LAYER_PRIORITY ?= omp workqueue tbb

.PHONY: demo test docs reproduce bench venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[all,test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/cchsal demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

# the site in docs/_build/html; every warning is an error; the gallery scripts run
docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

reproduce: $(STAMP)
	$(BIN)/cchsal reproduce --out report

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_cch.py

clean:
	rm -rf $(VENV) .pytest_cache report docs/_build docs/auto_examples docs/api docs/benchmarks/generated docs/sg_execution_times.rst
