"""The machinery of ``python -m fwexp tune``, shared by its targets (pid, ppo).

``space``: search spaces as data and the one converter from a trial's parameters to config
values and Hydra overrides; ``study``: storages, study creation, heartbeats, worker processes
and the trial table; ``ppo``: the PPO objective (each trial a real ``train`` run).
"""


class TuneError(ValueError):
    """A bad tune setting, search space or storage; one line naming the key or file."""
