"""A trained stable-baselines3 PPO model flown as a controller."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np


def _checkpoint_file(checkpoint: str | Path) -> Path:
    """The zip SB3 would load (it appends ``.zip`` when missing); FileNotFoundError naming it otherwise."""
    path = Path(checkpoint).expanduser()
    for candidate in (path, path.with_name(path.name + ".zip")):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"PPO checkpoint not found: {path} (nor {path.name}.zip); "
                            f"set controller.checkpoint to a model zip written by stable-baselines3's PPO.save")


class PolicyController:
    """Deterministic actions of a PPO model, checked against the env it will fly.

    :param checkpoint: path of the model zip (``PPO.save``).
    :param env: the env (its observation and action spaces must match the model's).
    :param deterministic: the policy's mean action (True) or a sample.
    """

    def __init__(self, checkpoint: str | Path, env, deterministic: bool = True):
        from stable_baselines3 import PPO  # torch is slow to import; only policies need it

        self.checkpoint = _checkpoint_file(checkpoint)
        self.model = PPO.load(str(self.checkpoint), device="cpu")
        self.deterministic = bool(deterministic)
        self.action_space = env.action_space
        self._check("observation", self.model.observation_space.shape, env.observation_space.shape)
        self._check("action", self.model.action_space.shape, env.action_space.shape)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], env) -> "PolicyController":
        """From ``conf/controller/ppo.yaml``."""
        if not cfg.get("checkpoint"):
            raise ValueError("controller.checkpoint: missing (path of a PPO model zip)")
        return cls(cfg["checkpoint"], env, deterministic=cfg.get("deterministic", True))

    def _check(self, space: str, found: tuple, expected: tuple) -> None:
        if tuple(found) != tuple(expected):
            raise ValueError(f"{self.checkpoint}: the model's {space} space has shape {tuple(found)}, "
                             f"the env's is {tuple(expected)} (trained with other task/aircraft settings?)")

    def reset(self) -> None:
        """PPO with an MLP/CNN policy keeps no state between steps; the env's history carries it."""

    def act(self, observation: np.ndarray, info: Mapping[str, Any] | None = None) -> np.ndarray:
        action, _ = self.model.predict(observation, deterministic=self.deterministic)
        return np.clip(np.asarray(action, dtype=np.float32), self.action_space.low, self.action_space.high)
