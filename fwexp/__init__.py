"""fwexp: deep-RL attitude control experiments for fixed-wing UAVs in JSBSim."""
import gymnasium as gym

__version__ = "0.1.0"

ENV_ID = "fwexp/Attitude-v0"
EPISODE_STEPS = 2000  # 20 s at 100 Hz, the paper's episode

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="fwexp.envs.attitude:AttitudeEnv", max_episode_steps=EPISODE_STEPS)
