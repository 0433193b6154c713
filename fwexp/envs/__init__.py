"""The Gymnasium environment and the one place it is built from plain keyword arguments."""
from typing import Mapping

from fwexp.envs.attitude import AttitudeEnv


def make_env(env_kwargs: Mapping, **overrides):
    """A registered ``fwexp/Attitude-v0`` (so with Gymnasium's checks), time limit ``episode_s``.

    :param env_kwargs: plain keyword arguments of :class:`AttitudeEnv` (``fwexp.config.env_kwargs``
        turns a composed config into them).
    :param overrides: keyword arguments that replace some of ``env_kwargs`` (e.g. ``episode_s``).
    """
    import gymnasium as gym

    import fwexp

    kwargs = {**dict(env_kwargs), **overrides}
    control_hz, episode_s = kwargs.get("control_hz", 100), kwargs.get("episode_s", 20.0)
    steps = max(int(round(float(episode_s) * float(control_hz))), 1) if control_hz and episode_s else 1
    return gym.make(fwexp.ENV_ID, max_episode_steps=steps, **kwargs)


__all__ = ["AttitudeEnv", "make_env"]
