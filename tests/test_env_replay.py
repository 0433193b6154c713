"""A short rollout's outputs, fixed bit for bit: observations, rewards, flags and every info value.

The digests were recorded before the env's speed work (main at 0745d04) and must not move when
the env is made faster or reorganised. A change of JSBSim, numpy or the X8 model moves them too:
then check why, and re-record with ``rollout_digest`` printed for each case.
"""
import hashlib

import numpy as np
import pytest

from fwexp.envs import AttitudeEnv, make_env
from fwexp.sim.wind import Gusty, Turbulence


def _feed(h, value) -> None:
    """Every value as exact bytes: arrays with dtype and shape, floats as hex, dicts in order."""
    if isinstance(value, dict):
        for k, v in value.items():
            h.update(repr(k).encode())
            _feed(h, v)
    elif isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode() + value.tobytes())
    elif isinstance(value, float):
        h.update(value.hex().encode())
    else:
        h.update(repr(value).encode())


def rollout_digest(env, seed: int, steps: int, options=None) -> str:
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed, options=options)
    _feed(h, obs)
    _feed(h, info)
    actions = np.random.default_rng(seed).uniform(-1.2, 1.2, (steps, env.action_space.shape[0])).astype(np.float32)
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        for value in (obs, reward, terminated, truncated, info, env.unwrapped.state, env.unwrapped.action):
            _feed(h, value)
        if terminated or truncated:
            for value in env.reset():
                _feed(h, value)
    return h.hexdigest()[:16]


CASES = {
    "moderate, drawn, registered": (lambda: make_env({}, wind="moderate", episode_s=1.5), 3, 400, None),
    "gusty, smoothness and alive": (  # a gust a second: the gusts overlap
        lambda: AttitudeEnv(wind=Gusty(Turbulence(severity="light"), gust_rate_per_min=60.0, gust_speed_mps=(2.0, 6.0),
                                          gust_duration_s=(1.0, 4.0), gust_direction="3d"), episode_s=2.0,
                            reward={"smoothness": {"lam": 0.1}, "alive": 0.5}),
        5, 250, None),
    "flat, three features, penalty, sines": (
        lambda: AttitudeEnv(flatten=True, history=3, features=["pitch_deg", "action", "roll_err_deg"],
                            termination="penalty", max_pitch_deg=12.0, max_rate_dps=150.0),
        7, 300, {"initial": {"roll_deg": 20.0}, "sines": {"roll_deg": {"amplitude": 10, "period_s": 1.0}}}),
    "light, setpoint changes, termination none": (
        lambda: AttitudeEnv(wind="light", setpoint={"changes": [1, 2], "min_hold_s": 0.5}, episode_s=2.0,
                            termination="none"),
        11, 250, None),
}
DIGESTS = {
    "moderate, drawn, registered": "06eb525e36c8f5d4",
    "gusty, smoothness and alive": "1fca9bebfa12c9ab",
    "flat, three features, penalty, sines": "81d705f714394a72",
    "light, setpoint changes, termination none": "7cd9116f43521434",
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_short_rollout_replays_bit_for_bit(case):
    build, seed, steps, options = CASES[case]
    assert rollout_digest(build(), seed, steps, options) == DIGESTS[case]


if __name__ == "__main__":  # python tests/test_env_replay.py: the digests of the env in use
    for name, (build, seed, steps, options) in CASES.items():
        print(f"    {name!r}: {rollout_digest(build(), seed, steps, options)!r},")
