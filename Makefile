# Two commands matter: `make run` and `make test`. Each one sets itself up
# (virtual environment, install, FMU build) and is idempotent.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.stamp-install
EXTRAS ?= test,mpi,ipopt
PYTEST_ARGS ?=

.PHONY: all setup fmus run test test-all bench clean

all: setup

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@# the install's own notices go to a log, shown only if it fails
	$(PY) -m pip install --quiet --upgrade pip > $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)
	$(PY) -m pip install --quiet -e ".[$(EXTRAS)]" >> $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)
	touch $(STAMP)

setup: $(STAMP) fmus

# The build command itself decides whether the FMUs are stale (hash of sources).
fmus: $(STAMP)
	$(VENV)/bin/mdo fmu build

# The main job: the paper's study with small budgets (heuristic, AIDEA, random starts), results in results/
run: setup
	$(VENV)/bin/mdo run studies/ssto_ascent_quick.yaml --workers 2

test: setup
	$(PY) -m pytest -q -m "not slow" $(PYTEST_ARGS)

test-all: setup
	$(PY) -m pytest -q $(PYTEST_ARGS)

bench: setup
	$(PY) -m pip install --quiet -e ".[bench]"
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
