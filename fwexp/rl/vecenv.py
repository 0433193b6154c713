"""A DummyVecEnv for fwexp's env: the same stepping, without SB3's per-step deepcopies of ``infos``
and of the observation buffer."""
from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv


class InfoSharingDummyVecEnv(DummyVecEnv):
    """``DummyVecEnv`` that hands the envs' info dicts on as they are.

    SB3 deep-copies every step's infos because an env might reuse its dicts; ``AttitudeEnv``
    builds new ones each step, and copying them (state, setpoint, errors, reward parts) took
    about a quarter of the CPU time of training (measured with cProfile, 4 envs). The
    observation, a single Box array, is copied with one numpy copy where SB3 deep-copies its
    buffer dict (about a tenth of a training worker's rollout, by cProfile). Only public
    attributes of ``DummyVecEnv`` are used (its buffers); other spaces step as SB3's.
    """

    def step_wait(self):
        if self.keys != [None]:  # not a single Box: SB3's own step
            return super().step_wait()
        for i, env in enumerate(self.envs):
            obs, self.buf_rews[i], terminated, truncated, info = env.step(self.actions[i])
            self.buf_dones[i] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated  # what SB3 reads to bootstrap
            if self.buf_dones[i]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = env.reset()
            self.buf_infos[i] = info
            self.buf_obs[None][i] = obs
        return self.buf_obs[None].copy(), np.copy(self.buf_rews), np.copy(self.buf_dones), list(self.buf_infos)
