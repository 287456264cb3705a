# Every target makes its own virtual environment (.venv) on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-slow bench bench-env clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)  ## the main job on its default config
	$(BIN)/python -m cogmodel.baselines

test: $(STAMP)  ## the fast test suite
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)  ## the long checks behind the slow marker (none selected is no failure)
	$(BIN)/python -m pytest -q -m slow || [ $$? -eq 5 ]

bench: bench-env  ## every benchmark, JSON figures under bench/

bench-env: $(STAMP)  ## batched engine against SyncVectorEnv
	$(BIN)/python -m bench.env --out bench/env.json

clean:
	rm -rf $(VENV) .pytest_cache
