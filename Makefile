# Set-up is automatic: every target below creates .venv on first use.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup bytecode demo test test-slow test-full lint bench clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU wheel of torch first (it lies on this machine's disk), so nothing pulls a CUDA build.
	$(PY) -m pip install -q "torch==2.13.0"
	$(PY) -m pip install -q -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)

# The project's own bytecode, compiled where Python does not write it itself
# (PYTHONDONTWRITEBYTECODE, as on this machine): 0.15-0.25 s off every command's start.
# Only changed sources are compiled again.
bytecode: $(STAMP)
	$(PY) -m compileall -q identification agents mlid mlid_env

demo: $(STAMP) bytecode
	$(VENV)/bin/mlid reproduce --runs 10000 --out mlid-report

# One BLAS thread: the tests' many small QR/lstsq calls run far slower with threads on 2 cores.
# `make test` is the fast suite (about 2 minutes on 2 cores, one pytest-xdist worker per core);
# tests marked `slow` (RL training and flights, notebooks, fault tests, fresh interpreters) run in
# `make test-slow`; CI runs both.
test: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -n auto -m "not slow"

test-slow: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -n auto -m slow

test-full: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -n auto

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do OPENBLAS_NUM_THREADS=1 $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) out mlid-report
