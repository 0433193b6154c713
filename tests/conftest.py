"""Fixtures shared by the tuning tests."""
import pytest
import yaml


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
