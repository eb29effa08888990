# swarmfire: every set-up step lives here, so a fresh machine with Python 3.11 and make needs
# nothing else.  `make reproduce` runs the main job, `make test` the default test suite.
PY ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
RUNS ?= 100
# test workers (pytest-xdist): this machine has 2 cores; JOBS=0 runs in one process.  worksteal:
# a worker that runs out of tests takes half of another's queue (xdist's default, load, left one
# worker idle for the last 43 s of a 515 s run while the other still had its queue)
JOBS ?= 2
XDIST := -n $(JOBS) --dist worksteal
# Bytecode for the test runs: an environment with PYTHONDONTWRITEBYTECODE=1 (this machine's) makes
# every test worker and every vehicle process compile every module again and pytest rewrite its
# asserts again (measured: a one-test run 4.8-5.7 CPU s against 2.9 with bytecode kept); the test
# targets keep the bytecode in one cache directory outside the source tree instead.
TEST_ENV := PYTHONDONTWRITEBYTECODE= PYTHONPYCACHEPREFIX=$(CURDIR)/.cache/pycache

.PHONY: setup reproduce test test-slow browser-deps clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	# MAVProxy for the stock-client tests, without its GUI-only dependencies (opencv, vtk,
	# wxPython maps: ~1.5 GB); what its headless console needs (pyserial) is in the test extra
	$(BIN)/python -m pip install --quiet --no-deps 'MAVProxy==1.8.75'
	touch $(STAMP)

setup: $(STAMP)

## The main job: the paper's Monte-Carlo with RUNS missions per configuration (paper: 100).
reproduce: $(STAMP)
	$(BIN)/swarmfire experiment --runs $(RUNS) --seed 1 --out results/paper-$(RUNS)

## The default test suite (slow and soak tests excluded, see pyproject.toml).
test: $(STAMP)
	$(TEST_ENV) $(BIN)/python -m pytest -q $(XDIST)

## A bounded slice of the slow tests (CI runs it too).
test-slow: $(STAMP)
	$(TEST_ENV) $(BIN)/python -m pytest -q $(XDIST) -m slow

## The headless browser of tests/test_web_gcs.py: Debian's chromium (installed only when missing,
## and only as root) and the playwright client library (pip extra web-test; no browser download).
browser-deps: $(STAMP)
	@if ! command -v chromium >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) \
	      || echo "browser-deps: chromium could not be installed; the browser test will skip"; \
	  else echo "browser-deps: chromium missing and not root; the browser test will skip"; fi; \
	fi
	$(BIN)/python -m pip install --quiet -e '.[test,web-test]'

clean:
	rm -rf $(VENV) results .pytest_cache .hypothesis .cache
