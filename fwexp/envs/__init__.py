from fwexp.envs.attitude import AttitudeEnv


def make_env(cfg, **overrides):
    """A registered ``fwexp/Attitude-v0`` from a composed config, time limit = ``task.episode_s``."""
    import gymnasium as gym

    import fwexp
    from fwexp.config import env_kwargs

    kwargs = {**env_kwargs(cfg), **overrides}
    steps = int(round(kwargs["episode_s"] * kwargs["control_hz"]))
    return gym.make(fwexp.ENV_ID, max_episode_steps=steps, **kwargs)


__all__ = ["AttitudeEnv", "make_env"]
