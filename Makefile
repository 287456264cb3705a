# Every target makes its own virtual environment (.venv) on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run baselines test test-slow bench bench-env bench-train clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)  ## the main job on its default config: train agent B
	$(BIN)/python -m cogmodel.train

baselines: $(STAMP)  ## the reference policies' returns
	$(BIN)/python -m cogmodel.baselines

test: $(STAMP)  ## the fast test suite
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)  ## the long checks behind the slow marker (none selected is no failure)
	$(BIN)/python -m pytest -q -m slow || [ $$? -eq 5 ]

bench: bench-env bench-train  ## every benchmark, JSON figures under bench/

bench-env: $(STAMP)  ## batched engine against SyncVectorEnv
	$(BIN)/python -m bench.env --out bench/env.json

bench-train: $(STAMP)  ## our trainer against a CleanRL-style loop, same network and game
	$(BIN)/python -m bench.train --out bench/train.json

clean:
	rm -rf $(VENV) .pytest_cache
