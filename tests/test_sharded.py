"""ShardedVecEnv: the envs a DummyVecEnv would make, stepped in two processes; LeanPPO's rollout
through it records what the stepwise rollout records, to float32 rounding."""
from __future__ import annotations

import functools
import json

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.monitor import Monitor

from fwexp.envs import make_env
from fwexp.rl.lean_ppo import LeanPPO
from fwexp.nets.policies import CnnMlpExtractor
from fwexp.rl.sharded import ShardedVecEnv
from fwexp.rl.vecenv import InfoSharingDummyVecEnv

ENV = {"episode_s": 0.3}  # a 30-step time limit: resets and bootstraps inside a 40-step rollout


def _env(flatten: bool = True):
    return Monitor(make_env({**ENV, "flatten": flatten}))


def venvs(n: int = 4, flatten: bool = True):
    """(a DummyVecEnv, a ShardedVecEnv over 2 processes) of the same envs, seeded alike."""
    fns = [functools.partial(_env, flatten)] * n
    out = InfoSharingDummyVecEnv(fns), ShardedVecEnv(fns, 2, chunk_steps=8)  # 5 chunks of a 40-step rollout
    for v in out:
        v.seed(3)
    return out


@pytest.fixture
def pair():
    dummy, sharded = venvs()
    yield dummy, sharded
    dummy.close()
    sharded.close()


def test_stepping_equals_a_dummy_vec_env_bit_for_bit(pair):
    dummy, sharded = pair
    assert sharded.slices == [slice(0, 2), slice(2, 4)] and len(sharded.processes) == 2
    np.testing.assert_array_equal(dummy.reset(), sharded.reset())
    actions = np.random.default_rng(0).uniform(-1, 1, (45, 4, 3)).astype(np.float32)
    for a in actions:  # past the 30-step limit: the auto-reset and its terminal observation
        (o1, r1, d1, i1), (o2, r2, d2, i2) = dummy.step(a), sharded.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert [sorted(i) for i in i1] == [sorted(i) for i in i2]
        for x, y in zip(i1, i2):
            if "terminal_observation" in x:
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
    assert d1.dtype == d2.dtype and o1.dtype == o2.dtype


def test_the_info_sharing_vec_env_steps_as_sb3s_own():
    """Its own copies (no deepcopy of infos or of the observation buffer) change nothing: the
    same observations, rewards and dones as SB3's DummyVecEnv, each observation a fresh array."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    fns = [functools.partial(_env, True)] * 2
    ours, sb3 = InfoSharingDummyVecEnv(fns), DummyVecEnv(fns)
    for v in (ours, sb3):
        v.seed(3)
    first = ours.reset()
    np.testing.assert_array_equal(first, sb3.reset())
    seen = [first]
    for a in np.random.default_rng(1).uniform(-1, 1, (35, 2, 3)).astype(np.float32):  # past the 30-step limit
        (o1, r1, d1, _), (o2, r2, d2, _) = ours.step(a), sb3.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert o1.dtype == o2.dtype and o1.shape == o2.shape
        seen.append(o1)
    assert not any(np.shares_memory(x, ours.buf_obs[None]) for x in seen)
    assert not np.array_equal(seen[0], seen[-1])  # each step handed over its own array, not a view of the buffer


def test_env_method_and_attrs_reach_every_share_in_env_order(pair):
    _, sharded = pair
    sharded.reset()
    params = sharded.env_method("set_reward_params", mu={"roll": 7.0, "pitch": 8.0, "airspeed": 9.0})
    assert len(params) == 4 and all(p["mu"]["roll"] == 7.0 for p in params)
    assert [p["mu"]["roll"] for p in sharded.env_method("set_reward_params", indices=[1, 3])] == [7.0, 7.0]
    sharded.set_attr("marker", 5, indices=[0, 3])
    assert sharded.get_attr("marker", indices=[0, 3]) == [5, 5]
    assert sharded.env_is_wrapped(Monitor) == [True] * 4


def test_an_error_in_a_worker_is_raised_here_and_the_worker_lives_on(pair):
    _, sharded = pair
    sharded.reset()
    with pytest.raises(AttributeError):
        sharded.env_method("no_such_method", indices=[3])
    assert sharded.env_is_wrapped(Monitor, indices=[3]) == [True]


def _model(venv, flatten: bool):
    kwargs = {} if flatten else {"features_extractor_class": CnnMlpExtractor, "share_features_extractor": False}
    return LeanPPO("MlpPolicy", venv, n_steps=40, batch_size=40, n_epochs=1, seed=7, device="cpu",
                   policy_kwargs={"log_std_init": -0.5, **kwargs})


@pytest.mark.parametrize("flatten", [True, False], ids=["mlp", "cnn"])
def test_a_sharded_rollout_records_what_the_stepwise_one_does(flatten):
    """Two rollouts of 40 steps: episodes of 30 steps end, reset and are bootstrapped in both."""
    buffers, episodes = [], []
    for venv in venvs(flatten=flatten):
        model = _model(venv, flatten)
        model.learn(320)  # 2 rollouts of 4 x 40; the second acts with the weights of the first update
        buffers.append(model.rollout_buffer)
        episodes.append([e["l"] for e in model.ep_info_buffer])
        venv.close()
    a, b = buffers
    np.testing.assert_allclose(a.observations, b.observations, atol=1e-5)
    np.testing.assert_allclose(a.actions, b.actions, atol=1e-5)
    np.testing.assert_allclose(a.rewards, b.rewards, atol=1e-5)  # the bootstrapped time-limit steps too
    np.testing.assert_allclose(a.values, b.values, atol=1e-5)
    np.testing.assert_allclose(a.log_probs, b.log_probs, atol=1e-4)
    np.testing.assert_array_equal(a.episode_starts, b.episode_starts)
    np.testing.assert_allclose(a.advantages, b.advantages, atol=1e-4)
    assert episodes[0] == episodes[1] and len(episodes[0]) == 8  # Monitor's episodes reach SB3's info buffer


def _sample_env():
    return Monitor(make_env({**ENV, "flatten": True, "reward": {"smoothness": {"mu": 1.0, "lam": 5.0, "charge": "sample"}}}))


def test_a_sharded_rollout_hands_the_samples_unclipped_as_the_stepwise_one_does():
    """reward.smoothness.charge=sample charges the change of the unclipped sample: both paths must
    hand it to the env (rewards equal), and the charge must differ from the applied action's."""
    rewards = []
    for hand in (True, False):
        fns = [_sample_env] * 4
        for venv in (InfoSharingDummyVecEnv(fns), ShardedVecEnv(fns, 2, chunk_steps=8))[: 2 if hand else 1]:
            venv.seed(3)
            model = LeanPPO("MlpPolicy", venv, n_steps=40, batch_size=40, n_epochs=1, seed=7, device="cpu",
                            policy_kwargs={"log_std_init": 0.5}, hand_samples=hand)
            model.learn(160)  # one rollout
            rewards.append(model.rollout_buffer.rewards.copy())
            venv.close()
    stepwise, sharded, clipped = rewards
    np.testing.assert_allclose(sharded, stepwise, atol=1e-5)
    assert np.abs(stepwise - clipped).max() > 0.1  # the samples beyond a bound are charged


def test_a_stop_during_the_rollout_ends_learning_at_that_step():
    from stable_baselines3.common.callbacks import BaseCallback

    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 40  # the 10th step of 4 envs

    _, venv = venvs()
    model = _model(venv, True)
    model.learn(160, callback=StopAt())
    assert model.num_timesteps == 40
    assert len(venv.env_method("set_reward_params")) == 4  # the rollout's other chunks were taken: it answers
    venv.close()


class FailingNets:
    """Acts as zero and fails at its third call: an error in the middle of a worker's rollout."""

    def __init__(self):
        self.calls = 0

    def __call__(self, obs):
        self.calls += 1
        if self.calls == 3:
            raise FloatingPointError("nets failed")
        return np.zeros((len(obs), 3), np.float32), np.zeros(len(obs), np.float32)

    def sample(self, mean, noise):
        return mean, np.zeros(len(mean), np.float32)

    def values(self, obs):
        return np.zeros(len(obs), np.float32)


def test_an_error_mid_rollout_is_raised_here_and_the_envs_answer_after(pair):
    _, sharded = pair
    obs = sharded.reset()
    with pytest.raises(FloatingPointError, match="nets failed"):
        list(sharded.rollout(FailingNets(), obs, np.zeros((40, 4, 3), np.float32), 0.99, -1.0, 1.0))
    assert len(sharded.reset()) == 4


def test_a_run_through_train_uses_both_processes_and_learns_alike(tmp_path):
    """algo.vec_env=sharded through the trainer: the same budget, the same episodes, nearly the same weights."""
    from fwexp.cli import compose_config
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    weights = []
    for kind in ("dummy", "sharded"):
        cfg = compose_config("train", [f"algo.vec_env={kind}", "algo.ppo.n_steps=64", "algo.ppo.batch_size=64",
                                       "task.episode_s=0.5"])
        th.set_num_threads(1)
        venv, _ = make_venv(cfg, seed=0)
        assert type(venv).__name__ == ("ShardedVecEnv" if kind == "sharded" else "InfoSharingDummyVecEnv")
        model = build_model(cfg, venv)
        model.learn(512)
        weights.append(th.cat([p.detach().flatten() for p in model.policy.parameters()]))
        venv.close()
    assert th.allclose(weights[0], weights[1], atol=1e-4)


def _eval_setup(n_flights: int = 2):
    from fwexp import config
    from fwexp.cli import compose_config
    from fwexp.eval.scenarios import named_set

    cfg = compose_config("train", [])
    _, flights = named_set("tuning", cfg.aircraft.airspeed_mps, n_flights)
    return config.env_kwargs(cfg), flights


def test_flights_flown_in_the_workers_equal_flights_flown_here(pair):
    from fwexp.cli import compose_config
    from fwexp.controllers import build_controller
    from fwexp.eval import rollout

    _, sharded = pair
    env_kwargs, flights = _eval_setup(3)
    make = functools.partial(build_controller, dict(compose_config("evaluate", ["controller=pid_tuned"]).controller))
    here = rollout.fly_many(env_kwargs, make, flights, seed=4)
    there = sharded.fly_many(env_kwargs, make, flights, seed=4)
    assert [r.index for r in there] == [0, 1, 2]
    for a, b in zip(here, there):
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.states, b.states)


def test_the_periodic_evaluation_flies_in_the_workers_and_scores_the_same(pair):
    """EvalCallback with a sharded training env: a PolicySnapshot flown in the workers, the
    same metrics row as the model flown in this process."""
    from fwexp.rl.eval_callback import EvalCallback

    dummy, sharded = pair
    env_kwargs, flights = _eval_setup(2)
    env_kwargs = {**env_kwargs, "flatten": True}
    from stable_baselines3.common.logger import configure

    calls = []
    flown_there = sharded.fly_many
    sharded.fly_many = lambda *a, **kw: calls.append(1) or flown_there(*a, **kw)
    rows, evaluators = [], []
    for venv in (sharded, dummy):  # the same weights: the same seed
        model = _model(venv, True)
        model.set_logger(configure(None, []))
        evaluators.append(EvalCallback(env_kwargs, flights, every_steps=0, seed=0))
        evaluators[-1].init_callback(model)
        rows.append(evaluators[-1].evaluate())
    there, here = rows
    sharded.close()  # the tuner's last evaluation comes after training closed the envs: in this process
    assert json.dumps(evaluators[0].evaluate(), sort_keys=True) == json.dumps(here, sort_keys=True)
    assert json.dumps(there, sort_keys=True) == json.dumps(here, sort_keys=True)
    assert there["episodes"] == 2 and there["success"]["all"] is not None and calls == [1]  # the closed envs were not asked


def test_callbacks_see_the_same_locals_on_both_paths():
    """The sharded replay hands each step's callbacks what the stepwise rollout hands them: SB3's
    names, the same values to float32 rounding (the observation after the step included)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Record(BaseCallback):
        def __init__(self):
            super().__init__()
            self.steps = []

        def _on_step(self) -> bool:
            self.steps.append({k: np.copy(self.locals[k]) for k in STEP_LOCALS} | {"keys": sorted(self.locals)})
            return True

    seen = []
    for venv in venvs():
        record = Record()
        _model(venv, True).learn(160, callback=record)  # one rollout of 4 x 40
        seen.append(record.steps)
        venv.close()
    stepwise, sharded = seen
    assert len(stepwise) == len(sharded) == 40
    for a, b in zip(stepwise, sharded):
        assert a["keys"] == b["keys"] and set(STEP_LOCALS) <= set(a["keys"])
        for k in STEP_LOCALS:
            np.testing.assert_allclose(a[k], b[k], atol=1e-5, err_msg=k)
    assert any(s["dones"].any() for s in stepwise)  # a flight ended and reset inside the rollout


STEP_LOCALS = ("actions", "clipped_actions", "values", "log_probs", "new_obs", "rewards", "dones", "n_steps")
