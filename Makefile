# fwexp — `make help` lists the targets.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.DEFAULT_GOAL := help
.PHONY: help install run train evaluate test test-slow test-all bench tune paper mutate clean

help: ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install torch==2.13.0  # the CPU build; an unpinned torch pulls a CUDA build of several GB
	$(PY) -m pip install -e ".[dev]"
	touch $(STAMP)

install: $(STAMP) ## create .venv and install fwexp (editable) with the dev extras

run: train ## the main job on its defaults: train the PPO controller and judge it beside the tuned PID

train: install ## python -m fwexp train: PPO on its defaults (a correction to pid_tuned, μ shrinking on airspeed, 1.2 M samples), 2-5 min on 2 cores, then the final evaluation
	$(PY) -m fwexp train

evaluate: install ## the fast one: the hand-set PID flies the 100 `steps` scenarios in calm air (python -m fwexp evaluate, ~15 s)
	$(PY) -m fwexp evaluate

test: install ## the default test suite: every test not marked slow (the README's command)
	$(PY) -m pytest -q

test-slow: install ## the tests marked slow: long end-to-end runs (CI runs them after `make test`)
	$(PY) -m pytest -q -m slow

test-all: install ## every test, slow ones included (make test + make test-slow in one run)
	$(PY) -m pytest -q -m ""

bench: install ## env speed against raw JSBSim; prints the figures of docs/BENCHMARKS.md
	$(PY) -m fwexp bench

tune: install ## Optuna tunes the PID gains on the tuning scenarios (python -m fwexp tune; target=ppo: PPO, docs/SWEEPS.md)
	$(PY) -m fwexp tune

# The runs behind docs/PAPER.md, then its tables: every claim at 3 seeds into PAPER_DIR (a second
# `make paper` skips the trained cells), then `report` writes docs/paper/*.md and splices them into
# docs/PAPER.md. PAPER_SMOKE=1: the same commands at a tiny budget on 2 flights (tests/test_paper_page.py).
PAPER_SEEDS ?= 0,1,2
PAPER_TABLES ?= docs/paper
PAPER_PAGE ?= docs/PAPER.md
PAPER_FIGURES ?= docs/figures/paper
ifdef PAPER_SMOKE
PAPER_DIR ?= outputs/paper_smoke
PAPER_TRAIN := train.timesteps=1024 algo.ppo.n_steps=256 algo.ppo.n_epochs=1 train.eval.every_steps=512 train.eval.episodes=1 train.checkpoint.every_steps=0 train.final_eval.episodes=2 train.final_eval.plots=0
PAPER_EVAL := eval.episodes=2 eval.plots=2
PAPER_CASES := nominal,elevator_0.5
else
PAPER_DIR ?= multirun/paper
# C3 flies all 100 flights of `steps`: at 30, its differences (1-4 flights) were inside the binomial error
PAPER_C3 := eval.plots=0
PAPER_CASES := glob(*)
endif
# the model-free policy C1-C3 fly, one per seed: fwexp's recipe of the paper (paper_c4's fixed-μ cells);
# PAPER_POLICY=grids/paper_literal_c4/reward.schedule.name-exponential: the literal setup's
PAPER_POLICY ?= grids/paper_c4/reward-shaped
PAPER_TRAIN_RUN = $(PY) -m fwexp train train.progress=false seed=$(PAPER_SEEDS) $(PAPER_TRAIN)
# evaluate's `seed` picks each seed's policy (${seed} in the file's path): the seeds of one policy form a cell
PAPER_EVAL_ANY = $(PY) -m fwexp evaluate -m seed=$(PAPER_SEEDS) eval.progress=false $(PAPER_EVAL)
PAPER_EVAL_RUN = $(PAPER_EVAL_ANY) 'controller.file=$(PAPER_DIR)/$(PAPER_POLICY)__seed-$${seed}/policy.yaml' 'eval.compare=[pid_tuned]'

paper: install ## every claim of docs/PAPER.md at 3 seeds, then its tables (docs/paper/*.md): ~1 h on 2 quiet cores, many times that on shared ones (docs/BENCHMARKS.md); PAPER_SMOKE=1: minutes
	$(PAPER_TRAIN_RUN) grid=paper_c4 hydra.sweep.dir=$(PAPER_DIR)/grids/paper_c4
	$(PAPER_TRAIN_RUN) grid=paper_c5 hydra.sweep.dir=$(PAPER_DIR)/grids/paper_c5
	$(PAPER_TRAIN_RUN) grid=paper_literal_c4 hydra.sweep.dir=$(PAPER_DIR)/grids/paper_literal_c4
	$(PAPER_TRAIN_RUN) grid=paper_literal_c5 hydra.sweep.dir=$(PAPER_DIR)/grids/paper_literal_c5
	$(PAPER_TRAIN_RUN) grid=paper_gusty hydra.sweep.dir=$(PAPER_DIR)/grids/paper_gusty
	$(PAPER_TRAIN_RUN) grid=paper_residual hydra.sweep.dir=$(PAPER_DIR)/grids/paper_residual
	$(PAPER_EVAL_RUN) scenarios=paper_steps wind=calm hydra.sweep.dir=$(PAPER_DIR)/c1/paper_steps
	$(PAPER_EVAL_RUN) scenarios=paper_sines wind=calm hydra.sweep.dir=$(PAPER_DIR)/c1/paper_sines
	$(PAPER_EVAL_RUN) wind=calm,light,moderate,severe,gusty hydra.sweep.dir=$(PAPER_DIR)/c2
	$(PAPER_EVAL_ANY) 'controller.file=$(PAPER_DIR)/grids/paper_residual/seed-$${seed}/policy.yaml' eval.label=ppo_residual 'eval.compare=[pid_tuned]' wind=calm,light,moderate,severe,gusty hydra.sweep.dir=$(PAPER_DIR)/c2_residual
	$(PAPER_EVAL_RUN) wind=moderate $(PAPER_C3) 'perturb=$(PAPER_CASES)' hydra.sweep.dir=$(PAPER_DIR)/c3/cases
	$(PAPER_EVAL_RUN) wind=moderate $(PAPER_C3) aircraft.perturb.random_pct=50,70,90 hydra.sweep.dir=$(PAPER_DIR)/c3/random
	$(PAPER_EVAL_RUN) wind=moderate $(PAPER_C3) aircraft.perturb.elevator=0.25,0.1 hydra.sweep.dir=$(PAPER_DIR)/c3/elevator
	$(PAPER_EVAL_RUN) wind=moderate $(PAPER_C3) aircraft.perturb.aileron=0.25,0.1 hydra.sweep.dir=$(PAPER_DIR)/c3/aileron
	$(PAPER_EVAL_ANY) 'controller.file=$(PAPER_DIR)/grids/paper_gusty/seed-$${seed}/policy.yaml' eval.label=ppo_gusty wind=calm,moderate,severe,gusty hydra.sweep.dir=$(PAPER_DIR)/gusty
	$(PY) -m fwexp evaluate controller=pid_tuned scenarios=heldout wind=moderate eval.progress=false $(PAPER_EVAL) hydra.run.dir=$(PAPER_DIR)/pid_heldout
	$(PY) -m fwexp report report.paper=$(PAPER_DIR) report.out=$(PAPER_TABLES) report.page=$(PAPER_PAGE) report.figures=$(PAPER_FIGURES) hydra.run.dir=$(PAPER_DIR)/report

mutate: install ## mutation testing of the env, reward, metrics, curriculum, PID, ... (slow: over an hour on 2 shared cores; docs/TESTING.md)
	$(VENV)/bin/mutmut run
	$(VENV)/bin/mutmut results

clean: ## remove the virtualenv and caches (outputs/ is kept)
	rm -rf $(VENV) .pytest_cache *.egg-info mutants
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
