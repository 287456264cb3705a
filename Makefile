# Every target makes its own virtual environment (.venv) on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.docs-installed
# The exact builds (the CPU torch, ruff); pyproject.toml holds the supported ranges.
PIP_INSTALL := $(BIN)/pip install --quiet -c constraints.txt
# The named sweeps and fits: the YAML files under sweeps/sweep/ and sweeps/fit/.
SWEEPS := $(sort $(basename $(notdir $(wildcard sweeps/sweep/*.yaml))))
FITS := $(sort $(basename $(notdir $(wildcard sweeps/fit/*.yaml))))
# make test: pytest-xdist workers (CI's machines have 2 cores); each keeps torch at 1 thread
# (tests/conftest.py). A module's tests share a worker, so its module fixtures (smoke trainings)
# run once.
TEST_JOBS ?= 2
# make test-slow: seconds per slow test (pytest-timeout); the fast ones' limit is in pyproject.toml.
# Its tests run on TEST_JOBS workers too, a module's tests on one worker (a module's servers and
# clusters are its own; most slow tests are one process's training or a subprocess's wait), the
# modules in their file order: the longest, the learning test (tests/test_agent_learns.py), first,
# beside the rest. The slowest tests' times are printed, for the budget in .ci/run.
SLOW_TEST_TIMEOUT ?= 1200

SWEEP ?=
LAUNCHER ?= basic
ARGS ?=
# Evaluated once per make, so the sweep and its figures name one directory.
NOW := $(shell date +%Y-%m-%d_%H-%M-%S)
SWEEP_DIR ?= multirun/$(SWEEP)/$(NOW)
FIT ?=
# make atlas: its sweeps, each into its own directory under ATLAS_DIR with its figures. A fixed
# directory, so make atlas again (with the same ARGS) finds its runs and finishes what is missing.
ATLAS_SWEEPS := atlas_smear atlas_ocular atlas_acuity
ATLAS_DIR ?= multirun/atlas
# The evaluate app's overrides for the atlas's evaluation jobs (EVAL_ARGS='episodes=200').
EVAL_ARGS ?=
# ARGS's launcher settings (partition, time, cores, memory): the evaluation jobs ask for them too.
LAUNCHER_ARGS = $(filter hydra.launcher.%,$(ARGS))
# The finished runs under a directory that hold no evaluation yet, comma-joined for run=a,b,...
PENDING_RUNS = $(BIN)/python -c 'import sys; from cogmodel import rundir; \
  print(",".join(str(r) for r in rundir.find_runs(sys.argv[1:], rundir.MODEL) if not (r / rundir.SETTINGS).is_file()))'

.PHONY: help run figures sweep atlas fit baselines play play-screenshot test test-slow lint docs bench bench-env bench-train bench-phases bench-play bench-device clean

help:  ## every target, with what it does
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -e 's/:.*## /\t/' -e 's/$$(SWEEPS)/$(subst $(eval) ,|,$(SWEEPS))/' \
	  -e 's/$$(FITS)/$(subst $(eval) ,|,$(FITS))/' | expand -t 14

RUNS ?= runs

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(PIP_INSTALL) -e '.[test,bench,lint]'
	touch $(STAMP)

$(DOCS_STAMP): $(STAMP)
	$(PIP_INSTALL) -e '.[test,bench,lint,docs]'
	touch $(DOCS_STAMP)

run: $(STAMP)  ## the main job on its default config: train agent B, evaluate it, draw the figures
	$(BIN)/python -m cogmodel.train
	$(BIN)/python -m analysis runs --out figures

figures: $(STAMP)  ## evaluate what needs it and draw every figure for the runs under RUNS into figures/
	$(BIN)/python -m analysis $(RUNS) --out figures

sweep: $(STAMP)  ## a named sweep (SWEEP=$(SWEEPS), LAUNCHER=basic|joblib|submitit_slurm, ARGS=overrides), then its figures
	@test -n "$(SWEEP)" || { echo "usage: make sweep SWEEP=<name> [LAUNCHER=joblib] [ARGS='seed=0 ...']; sweeps: $(SWEEPS)"; exit 2; }
	$(BIN)/python -m cogmodel.train --multirun +sweep=$(SWEEP) hydra/launcher=$(LAUNCHER) hydra.sweep.dir=$(SWEEP_DIR) $(ARGS)
	$(BIN)/python -m analysis $(SWEEP_DIR) --out $(SWEEP_DIR)/figures

atlas: $(STAMP)  ## the atlas's sweeps submitted together (LAUNCHER, ARGS as for sweep), their runs evaluated as jobs, each sweep's heat-maps; run again to finish it
	@# Each sweep in the background, so all three submit at once (a submitit submitter waits for
	@# its array): train (a failed job leaves the others running), evaluate what finished as
	@# jobs of the same launcher, then draw once every run is trained and evaluated. Unbuffered,
	@# so each sweep's log shows its progress as it goes.
	@mkdir -p $(ATLAS_DIR); pids=; export PYTHONUNBUFFERED=1; \
	for s in $(ATLAS_SWEEPS); do \
	  ( $(BIN)/python -m cogmodel.train --multirun +sweep=$$s hydra/launcher=$(LAUNCHER) \
	      hydra.sweep.dir=$(ATLAS_DIR)/$$s train.resume=true $(ARGS); trained=$$?; evaluated=0; \
	    runs=$$(test -d $(ATLAS_DIR)/$$s && $(PENDING_RUNS) $(ATLAS_DIR)/$$s); \
	    if [ -n "$$runs" ]; then \
	      $(BIN)/python -m cogmodel.evaluate --multirun "run=$$runs" hydra/launcher=$(LAUNCHER) \
	        hydra.sweep.dir=$(ATLAS_DIR)/evaluate/$$s $(LAUNCHER_ARGS) $(EVAL_ARGS) || evaluated=$$?; \
	    fi; \
	    [ $$trained -eq 0 ] && [ $$evaluated -eq 0 ] && \
	      $(BIN)/python -m analysis $(ATLAS_DIR)/$$s --out $(ATLAS_DIR)/$$s/figures \
	  ) > $(ATLAS_DIR)/$$s.log 2>&1 & pids="$$pids $$!"; \
	  echo "$$s: submitted, its log in $(ATLAS_DIR)/$$s.log"; \
	done; \
	set -- $$pids; failed=; \
	for s in $(ATLAS_SWEEPS); do \
	  if wait $$1; then echo "$$s: done, its figures in $(ATLAS_DIR)/$$s/figures"; \
	  else failed="$$failed $$s"; echo "$$s: unfinished (the end of $(ATLAS_DIR)/$$s.log follows)"; \
	    tail -n 5 $(ATLAS_DIR)/$$s.log | sed 's/^/  /'; fi; shift; \
	done; \
	test -z "$$failed" || { echo "unfinished:$$failed; make atlas ATLAS_DIR=$(ATLAS_DIR) again, with the same ARGS, finishes them"; exit 1; }

fit: $(STAMP)  ## an Optuna fit (FIT=$(FITS), ARGS=overrides); run it again in another shell to add a worker
	@test -n "$(FIT)" || { echo "usage: make fit FIT=<name> [ARGS='fit.n_trials=32 ...']; fits: $(FITS)"; exit 2; }
	$(BIN)/python -m cogmodel.fit +fit=$(FIT) $(ARGS)

baselines: $(STAMP)  ## the reference policies' returns
	$(BIN)/python -m cogmodel.baselines

play: $(STAMP)  ## serve the game for people to play as B (ARGS=overrides, e.g. 'play.episodes=20'); prints its URL
	$(BIN)/python -m cogmodel.play $(ARGS)

play-screenshot: $(STAMP)  ## the docs' screenshot of the gaze-contingent board, from the browser test (needs chromium)
	COGMODEL_PLAY_SCREENSHOT=docs/figures/play.png $(BIN)/python -m pytest -q -m slow -p no:randomly \
	  tests/test_play_browser.py -k real_browser

# The tests keep Python's compiled modules and pytest's rewritten test modules (__pycache__/), as
# Python does by default, where the environment turns that off: otherwise each worker and each app
# process the tests start compiles the package and the tests again (about 8 s a worker).
test test-slow: export PYTHONDONTWRITEBYTECODE :=

test: $(STAMP)  ## the fast test suite, on TEST_JOBS workers (default 2)
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) --dist loadscope

test-slow: $(STAMP)  ## the long checks behind the slow marker, on TEST_JOBS workers, SLOW_TEST_TIMEOUT s each (none selected is no failure)
	$(BIN)/python -m pytest -q -m slow -n $(TEST_JOBS) --dist loadfile --no-loadscope-reorder --durations=15 --timeout $(SLOW_TEST_TIMEOUT) || [ $$? -eq 5 ]

lint: $(STAMP)  ## ruff's lint rules and formatting check (pyproject.toml's [tool.ruff]); changes no file
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

docs: $(DOCS_STAMP)  ## the documentation site of mkdocs.yml into site/ (strict: a broken link fails)
	$(BIN)/mkdocs build --strict --site-dir site

bench: bench-env bench-train bench-phases bench-play bench-device  ## every benchmark, JSON figures under bench/

bench-env: $(STAMP)  ## batched engine against SyncVectorEnv
	$(BIN)/python -m bench.env --out bench/env.json

bench-train: $(STAMP)  ## our trainer against a CleanRL-style loop (same network and game) and sb3-contrib's RecurrentPPO
	$(BIN)/python -m bench.train --out bench/train.json

bench-phases: $(STAMP)  ## where one training update's time goes (engine, glimpse, forward, backward, ...)
	$(BIN)/python -m bench.phases --out bench/phases.json

bench-device: $(STAMP)  ## training steps/s at 256, 1,024 and 4,096 games on the accelerator against the CPU (CPU only where there is none)
	$(BIN)/python -m bench.device --out bench/device.json

bench-play: $(STAMP)  ## the play server's step latency, one session alone and 20 at once (paced like people, and unpaced)
	$(BIN)/python -m bench.play --out bench/play.json

clean:  ## remove the virtual environment and the caches (runs, fits and figures stay)
	rm -rf $(VENV) .pytest_cache .ruff_cache site
