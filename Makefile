# fwexp — `make help` lists the targets.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.DEFAULT_GOAL := help
.PHONY: help install run train evaluate test test-all bench tune mutate clean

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

train: install ## python -m fwexp train: PPO with the curriculum, ~6 min on 2 cores, then the final evaluation
	$(PY) -m fwexp train

evaluate: install ## the fast one: the PID flies the 100 `steps` scenarios (python -m fwexp evaluate, ~15 s)
	$(PY) -m fwexp evaluate

test: install ## the default test suite (no slow tests)
	$(PY) -m pytest -q

test-all: install ## every test, slow ones included
	$(PY) -m pytest -q -m ""

bench: install ## env speed against raw JSBSim; prints the figures of docs/BENCHMARKS.md
	$(PY) -m fwexp bench

tune: install ## Optuna tunes the PID gains on the tuning scenarios (python -m fwexp tune; target=ppo: PPO, docs/SWEEPS.md)
	$(PY) -m fwexp tune

mutate: install ## mutation testing of rewards, the env and the metrics (slow: ~20 min on 2 cores; docs/TESTING.md)
	$(VENV)/bin/mutmut run
	$(VENV)/bin/mutmut results

clean: ## remove the virtualenv and caches (outputs/ is kept)
	rm -rf $(VENV) .pytest_cache *.egg-info mutants
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
