# Two commands on a fresh machine:  `make studies`  (all studies -> results/)  and  `make test`.
# Each creates .venv with Python 3.12 (Drake 1.58 needs it) and installs the package on first use.
PYTHON ?= python3.12
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: studies test test-fast lint bench clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; Drake 1.58 needs Python 3.12 (pyenv install 3.12, or PYTHON=/path/to/python3.12 make ...)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

studies: $(STAMP)
	$(PY) -m studies $(ARGS)

# Every test, on two processes (one per core); a module's tests stay in one process, so a
# module that runs a study once for all its tests runs it once.
TEST_PROCESSES := -n 2 --dist loadfile

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -q $(TEST_PROCESSES) $(ARGS)

# The inner loop: every test not marked slow (pyproject.toml's markers).
test-fast: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -q -m "not slow" $(TEST_PROCESSES) $(ARGS)

# The benchmarks at full size (the main job runs them at their quick sizes), into results/bench/.
bench: $(STAMP)
	$(PY) -m studies.bench.trajopt --out results/bench $(ARGS)
	$(PY) -m studies.bench.monte_carlo --out results/bench $(ARGS)
	$(PY) -m studies.bench.abcd --out results/bench $(ARGS)
	$(PY) -m studies.bench.plants --out results/bench $(ARGS)
	$(PY) -m studies.bench.certificates --out results/bench $(ARGS)
	$(PY) -m studies.bench.mpc --out results/bench $(ARGS)

lint: $(STAMP)
	$(PY) -m ruff check .

clean:
	rm -rf $(VENV) results
