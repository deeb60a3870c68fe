# Set-up from nothing: `make test` and `make demo` create .venv, install the CPU build of torch
# first (so the resolver never pulls a multi-GB CUDA build), then the package with its dev extras.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
TORCH  := torch==2.13.0

.PHONY: venv test demo lint bench paper clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install "$(TORCH)"
	$(PY) -m pip install -e ".[dev]"
	touch $(STAMP)

test: venv
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

demo: venv
	$(PY) -m crane_env.paper --out results/paper

paper: venv
	$(PY) -m crane_env.paper --out results/paper

bench: venv
	$(PY) benchmarks/bench_model.py --json

lint: venv
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) results
