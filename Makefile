# wmrsim: `make demo` runs every bundled scenario into out/, `make test` runs the test suite.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install demo test test-quick bench lint clean pyc

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP) pyc

# Byte-compile wmrsim's own (editable) sources: where PYTHONDONTWRITEBYTECODE is set, Python
# would otherwise compile them again in every process (≈ 0.2 s of each `wmrsim run`).
# Only changed files are recompiled; a stale .pyc is never used (Python checks the mtime).
pyc: $(STAMP)
	$(PY) -m compileall -q src

demo: $(STAMP) pyc
	$(VENV)/bin/wmrsim run scenarios --out out
	for f in scenarios/fit/*.toml; do $(VENV)/bin/wmrsim fit "$$f" --out out || exit $$?; done

# Tests run in parallel processes (pytest-xdist), one per core up to 4: most of the suite's
# time is single-threaded JAX compilation. `PYTEST_WORKERS=0 make test` runs in one process.
PYTEST_WORKERS ?= auto
test: $(STAMP) pyc
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --maxprocesses=4

# Everything but the tests marked slow (subprocesses, bundled scenarios, sweeps).
test-quick: $(STAMP) pyc
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --maxprocesses=4 -m "not slow"

# The benchmarks' peers (numba, scipy) are a benchmark-only extra.
bench: $(STAMP) pyc
	$(PY) -m pip install --quiet -e ".[dev,bench]"
	$(PY) bench/run.py --out bench/results.json

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench

clean:
	rm -rf out .pytest_cache .hypothesis
