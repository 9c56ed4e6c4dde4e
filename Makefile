# wmrsim: `make demo` runs every bundled scenario into out/, `make test` runs the test suite
# but its slow end-to-end tests, `make test-all` all of it.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install demo test test-all bench lint clean pyc browser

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
	$(VENV)/bin/wmrsim run scenarios --out out --html --shared-plotly
	$(VENV)/bin/wmrsim export out/unicycle_slalom --to mcap -q
	$(VENV)/bin/wmrsim export out/unicycle_slalom --to rosbag2 -q
	for f in scenarios/fit/*.toml; do $(VENV)/bin/wmrsim fit "$$f" --out out || exit $$?; done
	for f in scenarios/estimation/*.toml; do $(VENV)/bin/wmrsim estimate "$$f" --out out || exit $$?; done
	$(VENV)/bin/wmrsim estimate scenarios/estimation/diffdrive_encoders_gnss.toml \
	  --data scenarios/estimation/diffdrive_log --out out/from_log

# Tests run in parallel processes (pytest-xdist), one per core up to 4: most of the suite's
# time is single-threaded JAX compilation. `PYTEST_WORKERS=0 make test` runs in one process.
# `make test` skips the tests marked slow (bundled scenarios one by one, subprocesses of the
# command, the statistical acceptance tests of fit, the browser tests), so that install and
# tests take ≲ 10 minutes on two cores; every command keeps an end-to-end test in it.
# `make test-all` runs the whole suite, the browser tests included (before a merge, in CI).
# --dist loadfile keeps a test file on one worker, so that a module's shared set-up (a fixture
# that compiles and runs scenarios once) is built once, not once per worker.
PYTEST_WORKERS ?= auto
PYTEST := $(PY) -m pytest -q -n $(PYTEST_WORKERS) --maxprocesses=4 --dist loadfile
test: $(STAMP) pyc
	$(PYTEST) -m "not slow"

test-all: $(STAMP) pyc browser
	$(PYTEST)

# Debian's chromium + chromedriver for the viewer's browser tests, installed only when missing
# and apt-get is usable (root); never fails the build (the browser tests then skip, saying why).
browser:
	@if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  (DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -q chromium \
	   chromium-driver >/dev/null 2>&1 || (timeout 300 apt-get update -q >/dev/null 2>&1 && \
	   DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -q chromium \
	   chromium-driver >/dev/null 2>&1)) || \
	  echo "make browser: could not install chromium; the browser tests will skip"; \
	else echo "make browser: no chromium and no root apt-get; the browser tests will skip"; fi

# The benchmarks' peers (numba, scipy) are a benchmark-only extra.
bench: $(STAMP) pyc
	$(PY) -m pip install --quiet -e ".[dev,bench]"
	$(PY) bench/run.py --out bench/results.json

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench

clean:
	rm -rf out .pytest_cache .hypothesis
