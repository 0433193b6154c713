"""The numpy actor that ``PolicyController`` flies gives SB3's ``predict(deterministic=True)``
actions to float tolerance: both extractors, every squash, with and without VecNormalize, on
observations the env emits and on ones far outside the training statistics."""
import numpy as np
from omegaconf import OmegaConf
import pytest

from fwexp.cli import compose_config
from fwexp.controllers import PolicyController
from fwexp.envs import make_env
from fwexp.nets.numpy_actor import NumpyActor
from fwexp.config import env_kwargs as env_config
from fwexp.rl.learners import build_model
from fwexp.rl.training_env import make_venv

TOL = 1e-5
SQUASHES = ("clip", "tanh_mean", "sde")


def trained_like(policy: str, squash: str, normalise: bool):
    """(cfg, model, normalizer, observations): a fresh PPO whose action mean reaches past [-1, 1],
    the VecNormalize statistics of 300 random-action steps, and observations: those steps, the
    same pushed 50 standard deviations out, and the raw observation scaled by 100 (there float32
    itself errs by a few 1e-6, SB3's torch as much as numpy, against a float64 forward pass)."""
    import torch as th

    one_std = ["policy.log_std_init=-1.0", "algo.caps.temporal=0"] if squash == "sde" else []  # gSDE: one std, no CAPS
    cfg = compose_config("train", [f"policy={policy}", f"policy.squash={squash}", "algo.n_envs=2", *one_std,
                                   f"algo.normalize.obs={str(normalise).lower()}", "algo.normalize.reward=false"])
    venv, normalizer = make_venv(cfg, 0)
    model = build_model(cfg, venv)
    rng = np.random.default_rng(0)
    venv.reset()
    flown = []
    for _ in range(150):  # VecNormalize (training mode) updates its statistics as it steps
        obs, *_ = venv.step(rng.uniform(-1, 1, (2, *venv.action_space.shape)).astype(np.float32))
        flown.append(normalizer.get_original_obs() if normalizer is not None else obs)
    venv.close()
    flown = np.concatenate(flown).astype(np.float32)
    spread = flown.std(axis=0) + 1e-3
    far = flown + 50.0 * spread * rng.choice([-1.0, 1.0], flown.shape)
    observations = np.concatenate([flown, far, 100.0 * flown]).astype(np.float32)
    linear = [m for m in model.policy.action_net.modules() if isinstance(m, th.nn.Linear)][0]
    with th.no_grad():  # a mean of order 1: the squash and the clip matter for some actions, not all
        linear.weight.mul_(200.0)
    return cfg, model, normalizer, observations


def sb3_actions(model, normalizer, observations) -> np.ndarray:
    """What evaluate flew before the numpy actor: VecNormalize's normalize_obs, predict, the clip."""
    obs = normalizer.normalize_obs(observations) if normalizer is not None else observations
    actions, _ = model.predict(obs, deterministic=True)
    return np.clip(actions, -1.0, 1.0)


@pytest.mark.parametrize("normalise", [False, True], ids=["raw", "vecnormalize"])
@pytest.mark.parametrize("squash", SQUASHES)
@pytest.mark.parametrize("policy", ["mlp", "cnn_mlp"])
def test_the_numpy_actor_gives_the_actions_of_sb3_predict(policy, squash, normalise):
    cfg, model, normalizer, observations = trained_like(policy, squash, normalise)
    expected = sb3_actions(model, normalizer, observations)
    got = NumpyActor(model.policy, normalizer)(observations)
    assert got.dtype == np.float32 and got.shape == expected.shape
    assert np.max(np.abs(got - expected)) <= TOL
    # both regimes: near or at the bounds (the tanh and the clip matter), and well inside them
    assert np.mean(np.abs(expected) > 0.9) > 0.1 and np.mean(np.abs(expected) < 0.5) > 0.1


@pytest.mark.parametrize("policy", ["mlp", "cnn_mlp"])
def test_the_controller_flies_the_numpy_actor_one_observation_at_a_time(policy):
    cfg, model, normalizer, observations = trained_like(policy, "tanh_mean", True)
    env = make_env(env_config(cfg))
    fast = PolicyController(model, env, normalizer=normalizer)
    reference = PolicyController(model, env, normalizer=normalizer, actor="sb3")
    env.close()
    assert isinstance(fast.actor, NumpyActor) and reference.actor is None
    picks = observations[::25]
    got = np.stack([fast.act(obs) for obs in picks])
    expected = np.stack([reference.act(obs) for obs in picks])
    assert got.dtype == expected.dtype == np.float32 and got.shape == (len(picks), *env.action_space.shape)
    assert np.max(np.abs(got - expected)) <= TOL


@pytest.mark.parametrize("squash", SQUASHES)
@pytest.mark.parametrize("policy", ["mlp", "cnn_mlp"])
def test_a_zip_is_rebuilt_from_its_signature_as_ppo_load_loads_it(policy, squash, tmp_path):
    """The policy is rebuilt from the zip's signature and its tensors, unpickling nothing: the same
    class, extractor, squash and weights as SB3's ``PPO.load`` (the reference, which unpickles; in a
    test, on our own zip), so the same actions on both actors."""
    from stable_baselines3 import PPO

    from fwexp.controllers.trained import TASK_ATTR, architecture

    cfg, model, _, observations = trained_like(policy, squash, False)
    setattr(model, TASK_ATTR, architecture(OmegaConf.to_container(cfg.policy, resolve=True), "ppo"))
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    env = make_env(env_config(cfg))
    fast = PolicyController(tmp_path / "model.zip", env)
    rebuilt = PolicyController(tmp_path / "model.zip", env, actor="sb3")
    reference = PolicyController(loaded, env, actor="sb3")
    env.close()
    assert fast.model is None and rebuilt.model is None and type(fast.policy) is type(loaded.policy)
    picks = observations[::25]
    expected = np.stack([reference.act(obs) for obs in picks])
    assert np.array_equal(np.stack([rebuilt.act(obs) for obs in picks]), expected)
    assert np.max(np.abs(np.stack([fast.act(obs) for obs in picks]) - expected)) <= TOL
    assert np.mean(np.abs(expected) > 0.9) > 0.1  # the wide mean came through the zip


def test_a_sampling_controller_keeps_sb3_and_a_bad_actor_is_one_line():
    cfg, model, normalizer, _ = trained_like("mlp", "clip", False)
    env = make_env(env_config(cfg))
    assert PolicyController(model, env, deterministic=False).actor is None  # samples: SB3's distribution
    with pytest.raises(ValueError, match="controller.actor: unknown 'onnx'"):
        PolicyController(model, env, actor="onnx")
    env.close()


def test_a_layer_the_numpy_actor_does_not_know_is_refused():
    from torch import nn

    _, model, _, _ = trained_like("mlp", "clip", False)
    model.policy.mlp_extractor.policy_net[1] = nn.SiLU()
    with pytest.raises(ValueError, match="no SiLU layer.*controller.actor=sb3"):
        NumpyActor(model.policy)


def test_both_actors_normalise_with_epsilon_inside_the_square_root():
    """VecNormalize's ``(obs - mean) / sqrt(var + eps)``, by hand: an entry of variance 0 (a feature
    that never moved in training) and eps 1e-8 has std 1e-4, so 1e-4 above its mean is 1.0.
    With eps outside the root (sqrt(var) + eps = 1e-8) it would be 1e4, clipped to 10."""
    import torch as th

    from fwexp.controllers.trained import ObsNormalizer, RunningStats
    from fwexp.nets.actor import DeterministicActor

    cfg, model, _, _ = trained_like("mlp", "clip", False)
    shape = model.policy.observation_space.shape
    stats = ObsNormalizer(RunningStats(np.zeros(shape), np.zeros(shape), 300.0), epsilon=1e-8, clip_obs=10.0)
    obs = np.full((1, *shape), 1e-4, dtype=np.float32)
    torch_actor = DeterministicActor(model.policy, stats)
    with th.no_grad():
        torch_x = (th.as_tensor(obs) - torch_actor.obs_mean) * torch_actor.obs_inv_std
    assert np.allclose(torch_x.numpy(), 1.0, atol=1e-3)
    assert np.allclose(NumpyActor(model.policy, stats).normalise(obs), 1.0, atol=1e-3)
    assert np.allclose(stats.normalize_obs(obs), 1.0, atol=1e-3)
    expected = NumpyActor(model.policy, ObsNormalizer(RunningStats(np.zeros(shape), np.ones(shape), 1.0), 0.0, 10.0))(
        np.ones_like(obs))  # the same network on the observation normalised to 1.0 another way
    with th.no_grad():
        assert np.allclose(torch_actor(th.as_tensor(obs)).numpy(), expected, atol=1e-5)
    assert np.allclose(NumpyActor(model.policy, stats)(obs), expected, atol=1e-5)
