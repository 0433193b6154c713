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

# The runs behind docs/PAPER.md, in a new folder each time (the grids skip the cells that finished).
ifndef PAPER_DIR
PAPER_DIR := outputs/paper/$(shell date +%Y-%m-%d_%H-%M-%S)
endif
PAPER_RUN ?= multirun/grid/paper_c4/reward-shaped__seed-0
EVAL_PAPER = $(PY) -m fwexp evaluate controller.file=$(PAPER_RUN)/policy.yaml 'eval.compare=[pid_tuned]' eval.progress=false

paper: install ## the runs behind docs/PAPER.md (C1-C5, C4/C5 literal, gusty training): ~5 h on 2 cores; PAPER_DIR=... to choose the folder
	$(PY) -m fwexp train grid=paper_c4 train.progress=false
	$(PY) -m fwexp train grid=paper_c5 train.progress=false
	$(PY) -m fwexp train grid=paper_literal_c4 train.progress=false
	$(PY) -m fwexp train grid=paper_literal_c5 train.progress=false
	$(EVAL_PAPER) scenarios=paper_steps wind=calm hydra.run.dir=$(PAPER_DIR)/c1_paper_steps
	$(EVAL_PAPER) scenarios=paper_sines wind=calm hydra.run.dir=$(PAPER_DIR)/c1_paper_sines
	$(EVAL_PAPER) -m wind=calm,light,moderate,severe,gusty hydra.sweep.dir=$(PAPER_DIR)/c2_winds
	$(EVAL_PAPER) -m wind=moderate eval.episodes=30 eval.plots=0 'perturb=glob(*)' hydra.sweep.dir=$(PAPER_DIR)/c3/cases
	$(EVAL_PAPER) -m wind=moderate eval.episodes=30 eval.plots=0 aircraft.perturb.random_pct=50,70,90 hydra.sweep.dir=$(PAPER_DIR)/c3/random
	$(EVAL_PAPER) -m wind=moderate eval.episodes=30 eval.plots=0 aircraft.perturb.elevator=0.25,0.1 hydra.sweep.dir=$(PAPER_DIR)/c3/elevator
	$(EVAL_PAPER) -m wind=moderate eval.episodes=30 eval.plots=0 aircraft.perturb.aileron=0.25,0.1 hydra.sweep.dir=$(PAPER_DIR)/c3/aileron
	$(PY) -m fwexp train reward=curriculum wind=gusty train.progress=false hydra.run.dir=$(PAPER_DIR)/gusty_curriculum
	$(PY) -m fwexp evaluate -m controller.file=$(PAPER_DIR)/gusty_curriculum/policy.yaml eval.label=ppo_gusty eval.progress=false wind=calm,moderate,severe,gusty hydra.sweep.dir=$(PAPER_DIR)/gusty_winds
	$(PY) -m fwexp report 'runs=[$(PAPER_DIR)/c2_winds]' report.out=$(PAPER_DIR)/report_c2
	$(PY) -m fwexp report 'runs=[$(PAPER_DIR)/c3]' report.out=$(PAPER_DIR)/report_c3
	$(PY) -m fwexp report 'runs=[multirun/grid/paper_c4,multirun/grid/paper_c5]' report.out=$(PAPER_DIR)/report_c4_c5
	$(PY) -m fwexp report 'runs=[multirun/grid/paper_literal_c4,multirun/grid/paper_literal_c5]' report.out=$(PAPER_DIR)/report_literal
	$(PY) -m fwexp report 'runs=[$(PAPER_DIR)/gusty_winds,$(PAPER_DIR)/c2_winds]' report.out=$(PAPER_DIR)/report_gusty

mutate: install ## mutation testing of the env, reward, metrics, curriculum, PID, ... (slow: over an hour on 2 shared cores; docs/TESTING.md)
	$(VENV)/bin/mutmut run
	$(VENV)/bin/mutmut results

clean: ## remove the virtualenv and caches (outputs/ is kept)
	rm -rf $(VENV) .pytest_cache *.egg-info mutants
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
