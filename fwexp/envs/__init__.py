"""The Gymnasium environment and the one place it is built from plain keyword arguments."""
from typing import Mapping

from fwexp.envs.attitude import AttitudeEnv
from fwexp.envs.task import task_defaults


def make_env(env_kwargs: Mapping, **overrides):
    """A registered ``fwexp/Attitude-v0`` (so with Gymnasium's checks), time limit ``episode_s``.

    :param env_kwargs: plain keyword arguments of :class:`AttitudeEnv` (``fwexp.config.env_kwargs``
        turns a composed config into them).
    :param overrides: keyword arguments that replace some of ``env_kwargs`` (e.g. ``episode_s``).
    """
    import gymnasium as gym

    import fwexp

    kwargs = {**dict(env_kwargs), **overrides}
    timing = {**task_defaults(), **kwargs}  # as the env completes them
    try:
        steps = max(int(round(float(timing["episode_s"]) * float(timing["control_hz"]))), 1)
    except (TypeError, ValueError, OverflowError):
        steps = 1  # not a count (NaN, inf, text): the env's constructor names the argument
    return gym.make(fwexp.ENV_ID, max_episode_steps=steps, **kwargs)


__all__ = ["AttitudeEnv", "make_env"]
