# Every target makes its own virtual environment (.venv) on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

SWEEP ?=
LAUNCHER ?= basic
ARGS ?=
# Evaluated once per make, so the sweep and its figures name one directory.
NOW := $(shell date +%Y-%m-%d_%H-%M-%S)
SWEEP_DIR ?= multirun/$(SWEEP)/$(NOW)
FIT ?=

.PHONY: run figures sweep fit baselines test test-slow bench bench-env bench-train bench-phases clean

RUNS ?= runs

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

run: $(STAMP)  ## the main job on its default config: train agent B, evaluate it, draw the figures
	$(BIN)/python -m cogmodel.train
	$(BIN)/python -m analysis runs --out figures

figures: $(STAMP)  ## evaluate what needs it and draw every figure for the runs under RUNS into figures/
	$(BIN)/python -m analysis $(RUNS) --out figures

sweep: $(STAMP)  ## a named sweep (SWEEP=noise|fixation|mix, LAUNCHER=basic|joblib|submitit_slurm, ARGS=overrides), then its figures
	@test -n "$(SWEEP)" || { echo "usage: make sweep SWEEP=<name> [LAUNCHER=joblib] [ARGS='seed=0 ...']; sweeps: $$(ls sweeps/sweep | sed 's/.yaml//' | tr '\n' ' ')"; exit 2; }
	$(BIN)/python -m cogmodel.train --multirun +sweep=$(SWEEP) hydra/launcher=$(LAUNCHER) hydra.sweep.dir=$(SWEEP_DIR) $(ARGS)
	$(BIN)/python -m analysis $(SWEEP_DIR) --out $(SWEEP_DIR)/figures

fit: $(STAMP)  ## an Optuna fit (FIT=recipe|recovery|noise, ARGS=overrides); run it again in another shell to add a worker
	@test -n "$(FIT)" || { echo "usage: make fit FIT=<name> [ARGS='fit.n_trials=32 ...']; fits: $$(ls sweeps/fit | sed 's/.yaml//' | tr '\n' ' ')"; exit 2; }
	$(BIN)/python -m cogmodel.fit +fit=$(FIT) $(ARGS)

baselines: $(STAMP)  ## the reference policies' returns
	$(BIN)/python -m cogmodel.baselines

test: $(STAMP)  ## the fast test suite
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)  ## the long checks behind the slow marker (none selected is no failure)
	$(BIN)/python -m pytest -q -m slow || [ $$? -eq 5 ]

bench: bench-env bench-train bench-phases  ## every benchmark, JSON figures under bench/

bench-env: $(STAMP)  ## batched engine against SyncVectorEnv
	$(BIN)/python -m bench.env --out bench/env.json

bench-train: $(STAMP)  ## our trainer against a CleanRL-style loop (same network and game) and sb3-contrib's RecurrentPPO
	$(BIN)/python -m bench.train --out bench/train.json

bench-phases: $(STAMP)  ## where one training update's time goes (engine, glimpse, forward, backward, ...)
	$(BIN)/python -m bench.phases --out bench/phases.json

clean:
	rm -rf $(VENV) .pytest_cache
