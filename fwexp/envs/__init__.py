import re

from fwexp.envs.attitude import AttitudeEnv


def make_env(cfg, **overrides):
    """A registered ``fwexp/Attitude-v0`` from a composed config, time limit = ``task.episode_s``.

    The env's errors start with its argument (``control_hz must be ...``); the ones about a
    ``task`` argument are re-raised naming the config key (``task.control_hz must be ...``).
    """
    import gymnasium as gym

    import fwexp
    from fwexp.config import env_kwargs

    kwargs = {**env_kwargs(cfg), **overrides}
    try:
        steps = int(round(kwargs["episode_s"] * kwargs["control_hz"]))
    except (TypeError, ValueError, OverflowError):
        steps = None  # not a count (NaN, inf): the env's constructor names the argument
    try:
        return gym.make(fwexp.ENV_ID, max_episode_steps=steps, **kwargs)
    except ValueError as exc:
        head = re.match(r"\w+", str(exc))
        if head and head.group(0) in cfg.task:
            raise ValueError(f"task.{exc}") from None
        raise


__all__ = ["AttitudeEnv", "make_env"]
