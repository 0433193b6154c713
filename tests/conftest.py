"""Fixtures shared by the tests: the guard of the repository's run dirs, the tuning tests' sweep."""
from pathlib import Path

import pytest
import yaml

REPO_DIR = Path(__file__).resolve().parents[1]
# Hydra run dirs as the default paths lay them out (conf/paths/default.yaml): a run, a multirun's
# cell, a named grid's cell. Runs someone put elsewhere on purpose (hydra.run.dir=outputs/exp/...) are not a test's.
DEFAULT_RUN_DIRS = ("outputs/*/*/*", "multirun/*/*/*/*", "multirun/grid/*/*")


def _runs_in_repo() -> set[str]:
    """The Hydra run dirs (folders holding .hydra/) on the default paths inside the repository."""
    return {str(p.parent.relative_to(REPO_DIR)) for pattern in DEFAULT_RUN_DIRS
            for p in REPO_DIR.glob(f"{pattern}/.hydra")}


@pytest.fixture(scope="session", autouse=True)
def repository_run_dirs_untouched():
    """Tests write in their tmp dirs only: a run dir a test leaves in the repository (a command run
    on the default paths from the repository) fails the session, naming it."""
    before = _runs_in_repo()
    yield
    new = sorted(_runs_in_repo() - before)
    if new:
        pytest.fail(f"tests wrote into the repository: {', '.join(new)} (give them tmp_path: hydra.run.dir= or a cwd)")


@pytest.fixture
def tiny_ppo_sweep(tmp_path):
    """sweeps/ppo.yaml's kinds of entries with a budget of seconds: 1024 timesteps, one env,
    2 s episodes, one evaluation flight every 512 timesteps."""
    from fwexp.tuning.space import load_sweep

    sweep = load_sweep("sweeps/ppo.yaml")
    sweep["budget"] = {"timesteps": 1024, "eval_every_steps": 512, "eval_episodes": 1}
    # the start (trial 0) must lie in the narrowed ranges
    sweep["trial_overrides"] += ["algo.n_envs=1", "task.episode_s=2", "algo.ppo.n_epochs=1", "algo.ppo.n_steps=256",
                                 "algo.ppo.batch_size=64"]
    sweep["params"]["algo.ppo.n_steps"] = {"pow2": [8, 9]}
    sweep["params"]["algo.ppo.batch_size"] = {"pow2": [6, 7]}
    sweep["params"]["algo.ppo.n_epochs"] = {"int": [1, 2]}
    path = tmp_path / "tiny_ppo.yaml"
    path.write_text(yaml.safe_dump(sweep, sort_keys=False))
    return path
