"""LeanPPO acts as SB3's PPO does: the same first rollout from the same seed, to float32 rounding."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from fwexp.envs import make_env
from fwexp.rl.caps import Caps
from fwexp.rl.lean_ppo import LeanPPO
from fwexp.rl.rollout_engine import RolloutNets
from fwexp.nets.policies import CnnMlpExtractor, TanhMeanPolicy

CNN = {"features_extractor_class": CnnMlpExtractor, "share_features_extractor": False}
POLICIES = {"mlp": ("MlpPolicy", {}, True), "tanh_mean": (TanhMeanPolicy, {}, True), "cnn": ("MlpPolicy", CNN, False)}


def venv(flatten: bool, n: int = 2):
    env = DummyVecEnv([lambda: make_env({"episode_s": 0.3, "flatten": flatten})] * n)  # a 30-step time limit
    env.seed(3)
    return env


def model(cls, name: str, n_steps: int = 40, **kw):
    policy, policy_kwargs, flatten = POLICIES[name]
    kw = {"batch_size": 40, "n_epochs": 1, **kw}
    return cls(policy, venv(flatten), n_steps=n_steps, seed=7, device="cpu",
               policy_kwargs={"log_std_init": -0.5, **policy_kwargs}, **kw)


def learned(cls, name: str, steps: int, **kw):
    """A model built and trained at once: the seed sets torch's global generator, which the next
    model's construction would reseed."""
    m = model(cls, name, **kw)
    m.learn(steps)
    return m


@pytest.mark.parametrize("name", POLICIES)
def test_rollout_nets_compute_the_policy(name):
    m = model(LeanPPO, name)
    obs = m.env.reset().astype(np.float32)
    nets = RolloutNets(m.policy)
    mean, values = nets(obs)
    actions, log_probs = nets.sample(mean)
    with th.no_grad():
        dist = m.policy.get_distribution(th.as_tensor(obs))
        np.testing.assert_allclose(mean, dist.distribution.mean.numpy(), atol=1e-6)
        np.testing.assert_allclose(values, m.policy.predict_values(th.as_tensor(obs)).numpy().ravel(), atol=1e-5)
        np.testing.assert_allclose(log_probs, dist.log_prob(th.as_tensor(actions)).numpy(), atol=1e-5)
    np.testing.assert_allclose(nets.values(obs), values, atol=0)


@pytest.mark.parametrize("name", POLICIES)
def test_first_rollout_is_sb3s(name):
    """Episodes of 30 steps in a 40-step rollout: resets and time-limit bootstrapping are in it."""
    a, b = (learned(cls, name, 40).rollout_buffer for cls in (LeanPPO, PPO))  # after the rollout's update
    np.testing.assert_allclose(a.actions, b.actions, atol=1e-5)
    np.testing.assert_allclose(a.observations, b.observations, atol=1e-5)
    np.testing.assert_allclose(a.rewards, b.rewards, atol=1e-5)  # the bootstrapped time-limit steps too
    np.testing.assert_allclose(a.values, b.values, atol=1e-5)
    np.testing.assert_allclose(a.log_probs, b.log_probs, atol=1e-4)
    np.testing.assert_allclose(a.returns, b.returns, atol=1e-4)
    assert a.episode_starts[30].all()  # every flight reached its time limit inside the rollout


def test_a_seed_fixes_the_run():
    runs = []
    for _ in range(2):
        m = learned(LeanPPO, "mlp", 80)
        runs.append(th.cat([p.detach().flatten() for p in m.policy.parameters()]))
    assert th.equal(*runs)


def test_gsde_takes_sb3s_path():
    lean, sb3 = (learned(cls, "mlp", 40, use_sde=True) for cls in (LeanPPO, PPO))
    np.testing.assert_array_equal(lean.rollout_buffer.actions, sb3.rollout_buffer.actions)


def _state(m):
    buffer = {k: getattr(m.rollout_buffer, k).copy() for k in
              ("observations", "actions", "rewards", "returns", "episode_starts", "values", "log_probs", "advantages")}
    buffer["generator_ready"] = m.rollout_buffer.generator_ready  # after an update: flat, in SB3's (env, step) order
    return copy.deepcopy(m.policy.state_dict()), copy.deepcopy(m.policy.optimizer.state_dict()), buffer


def _updated(m, state, train) -> th.Tensor:
    """The parameters after one update from ``state`` (policy, optimizer, rollout buffer)."""
    policy, optimizer, buffer = copy.deepcopy(state)
    m.policy.load_state_dict(policy)
    m.policy.optimizer.load_state_dict(optimizer)
    for key, value in buffer.items():
        setattr(m.rollout_buffer, key, value)
    np.random.seed(5)  # the minibatch draw
    train()
    return th.cat([p.detach().flatten() for p in m.policy.parameters()])


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("name", POLICIES)
def test_the_update_is_sb3s_bit_for_bit(name, threads):
    """LeanPPO.train against PPO.train on the same rollout and state: the same parameters, with
    the critic's half on a second thread or not."""
    m = learned(LeanPPO, name, 40, n_epochs=2, batch_size=16, update_threads=threads)  # 80 samples: 5 minibatches, a short last one
    state = _state(m)
    ours = _updated(m, state, m.train)
    sb3s = _updated(m, state, lambda: PPO.train(m))
    assert th.equal(ours, sb3s)


def test_the_update_with_a_target_kl_stops_as_sb3s():
    m = learned(LeanPPO, "mlp", 40, n_epochs=4, batch_size=8, target_kl=1e-4, learning_rate=1e-2)
    state = _state(m)
    assert th.equal(_updated(m, state, m.train), _updated(m, state, lambda: PPO.train(m)))


def test_consecutive_pairs_stay_in_an_episode_and_a_rollout():
    from fwexp.rl.lean_ppo import FlatRollout
    m = learned(LeanPPO, "mlp", 40)  # 2 envs x 40 steps, episodes of 30 steps: a start at step 30
    data = FlatRollout(m.rollout_buffer)
    ok = data.next_ok.numpy().reshape(2, 40)  # (env, step), as SB3 flattens
    assert not ok[:, 39].any()  # the rollout's last step has no next step in the buffer
    assert not ok[:, 29].any() and ok[:, 28].all() and ok[:, 30].all()  # step 30 starts a new flight


def _mean_change(m, per_channel: bool = False):
    """Mean |change of the flown mean action (clipped to [-1, 1])| between consecutive steps of the same flight."""
    from fwexp.rl.lean_ppo import FlatRollout, actor_mean
    data = FlatRollout(m.rollout_buffer)
    pairs = th.nonzero(data.next_ok).flatten()
    with th.no_grad():
        flown = [actor_mean(m.policy, data.obs[i]).clamp(-1, 1) for i in (pairs + 1, pairs)]
        change = (flown[0] - flown[1]).abs()
        return change.mean(dim=0).tolist() if per_channel else change.mean().item()


@pytest.mark.parametrize("term", ["temporal", "spatial"])
def test_caps_makes_the_mean_action_change_less(term):
    """The same rollout and update, with and without a heavy CAPS term."""
    plain = learned(LeanPPO, "mlp", 40, n_epochs=20, learning_rate=3e-3)
    state = _state(plain)
    caps = model(LeanPPO, "mlp", n_epochs=20, learning_rate=3e-3, caps=Caps(**{term: 10.0}))
    caps.rollout_buffer = plain.rollout_buffer
    caps._logger = plain.logger
    results = {}
    for name, m in (("plain", plain), ("caps", caps)):
        _updated(m, state, m.train)
        results[name] = _mean_change(m)
    assert results["caps"] < 0.5 * results["plain"], results


def test_caps_on_named_channels_leaves_the_others_alone():
    """CAPS on channel 0 alone: its change falls, the others' change as without CAPS."""
    plain = learned(LeanPPO, "mlp", 40, n_epochs=20, learning_rate=3e-3)
    state = _state(plain)
    caps = model(LeanPPO, "mlp", n_epochs=20, learning_rate=3e-3, caps=Caps(temporal=10.0, channels=[0]))
    caps.rollout_buffer, caps._logger = plain.rollout_buffer, plain.logger
    change = {}
    for name, m in (("plain", plain), ("caps", caps)):
        _updated(m, state, m.train)
        change[name] = _mean_change(m, per_channel=True)
    assert change["caps"][0] < 0.5 * change["plain"][0], change
    assert change["caps"][1:] == pytest.approx(change["plain"][1:], rel=0.5), change


def test_caps_factors_weigh_each_channel():
    """Factors 3, 0, 0 on all three channels are CAPS on channel 0 alone (a mean over 3 columns, each
    but one weighed 0, is a third of that one's mean), and a factor 1 on each is no factor at all."""
    plain = learned(LeanPPO, "mlp", 40)
    state = _state(plain)
    after = {}
    for name, kw in (("first", {"channels": [0]}), ("factors", {"weights": [3.0, 0.0, 0.0]}),
                     ("all", {}), ("ones", {"weights": [1.0, 1.0, 1.0]})):
        m = model(LeanPPO, "mlp", caps=Caps(temporal=1.0, spatial=1.0, **kw))
        m.rollout_buffer, m._logger = plain.rollout_buffer, plain.logger
        th.manual_seed(3)  # the spatial term's noise
        after[name] = _updated(m, state, m.train)
    assert th.allclose(after["factors"], after["first"], atol=1e-6)
    assert th.allclose(after["ones"], after["all"], atol=1e-6)
    assert not th.allclose(after["first"], after["all"], atol=1e-4)
    with pytest.raises(ValueError, match=r"algo.caps.weights\[1\] must be a number >= 0"):
        Caps(temporal=1.0, weights=[1.0, -1.0, 1.0])


def test_spatial_factors_weigh_the_spatial_term_alone():
    """spatial_weights 3, 0, 0 is the spatial term on channel 0 alone, the temporal term left on all
    three; factors 1 are none; and from the config the factors go by channel name."""
    plain = learned(LeanPPO, "mlp", 40)
    state = _state(plain)
    after = {}
    for name, caps in (("split", Caps(temporal=1.0, spatial=1.0, spatial_weights=[3.0, 0.0, 0.0])),
                       ("ones", Caps(temporal=1.0, spatial=1.0, spatial_weights=[1.0, 1.0, 1.0])),
                       ("all", Caps(temporal=1.0, spatial=1.0)),
                       ("temporal", Caps(temporal=1.0))):
        m = model(LeanPPO, "mlp", caps=caps)
        m.rollout_buffer, m._logger = plain.rollout_buffer, plain.logger
        th.manual_seed(3)  # the spatial term's noise
        after[name] = _updated(m, state, m.train)
    assert th.allclose(after["ones"], after["all"], atol=1e-6)
    assert not th.allclose(after["split"], after["all"], atol=1e-4)
    assert not th.allclose(after["split"], after["temporal"], atol=1e-4)
    conf = {"temporal": 0.5, "spatial": 0.1, "sigma": 0.05, "channels": None, "weights": {"elevator": 6.0},
            "spatial_weights": {"elevator": 0.0}}
    term = Caps.from_config(conf, ["aileron", "elevator", "throttle"])
    assert term.weights == (1.0, 6.0, 1.0) and term.spatial_weights == (1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"algo.caps.spatial_weights: 'rudder' is not a CAPS channel"):
        Caps.from_config({**conf, "spatial_weights": {"rudder": 1.0}}, ["aileron", "elevator", "throttle"])


@pytest.mark.parametrize("caps", [0.0, 1.0])
def test_the_update_logs_its_time_and_its_caps_term(caps):
    from stable_baselines3.common.logger import configure

    m = learned(LeanPPO, "mlp", 40, caps=Caps(temporal=caps))
    m.set_logger(configure(None, []))  # a logger that keeps the values, writes nowhere
    m.train()
    logged = m.logger.name_to_value
    assert logged["time/update_s"] > 0
    assert ("train/caps_loss" in logged) == (caps > 0)


@pytest.mark.parametrize("hand", [False, True])
def test_hand_samples_steps_the_env_with_the_unclipped_samples(hand):
    m = model(LeanPPO, "mlp", hand_samples=hand)
    m.policy.log_std.data.fill_(1.0)  # std e: most samples beyond a bound
    handed = []
    step = m.env.step
    m.env.step = lambda actions: handed.append(np.array(actions)) or step(actions)
    m.learn(40)
    assert (np.abs(np.concatenate(handed)).max() > 1.0) == hand


def test_caps_refuses_what_it_cannot_train():
    with pytest.raises(ValueError, match="algo.caps.temporal must be a number >= 0"):
        Caps(temporal=-1.0)
    with pytest.raises(ValueError, match="algo.ppo.update_threads"):
        model(LeanPPO, "mlp", update_threads=3)
    with pytest.raises(ValueError, match="gSDE"):
        model(LeanPPO, "mlp", caps=Caps(temporal=1.0), use_sde=True)
    with pytest.raises(ValueError, match="reward.smoothness.charge=sample"):
        model(LeanPPO, "mlp", hand_samples=True, use_sde=True)


def test_a_checkpoint_of_caps_as_attributes_loads_with_its_term(tmp_path):
    """Checkpoints before the Caps term kept CAPS as five attributes of the model: a resume of
    one trains with the same term."""
    m = model(LeanPPO, "mlp")
    m.caps_temporal, m.caps_spatial, m.caps_sigma, m.caps_channels, m.caps_weights = 0.5, 0.0, 0.1, [0, 1], None
    m.save(tmp_path / "old.zip")
    loaded = LeanPPO.load(tmp_path / "old.zip", device="cpu")
    assert loaded.caps == Caps(temporal=0.5, sigma=0.1, channels=(0, 1))
    assert not hasattr(loaded, "caps_temporal")
    for key in ("caps_temporal", "caps_spatial", "caps_sigma", "caps_channels", "caps_weights"):
        delattr(m, key)
    m.caps = Caps(spatial=0.2)
    m.save(tmp_path / "new.zip")
    assert LeanPPO.load(tmp_path / "new.zip", device="cpu").caps == Caps(spatial=0.2)
