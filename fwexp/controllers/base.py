"""What `evaluate` flies: anything that turns an observation and the env's info into an action."""
from __future__ import annotations

from typing import Any, Mapping, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A controller for :class:`fwexp.envs.AttitudeEnv`.

    Call :meth:`reset` at the start of every episode, then :meth:`act` once per env step
    with the observation and ``info`` that ``reset``/``step`` returned last.
    """

    def reset(self) -> None:
        """Forget the previous episode (integrators, filters, recurrent state)."""

    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """The normalised action, in [-1, 1] per channel of ``env.aircraft.channel_names``."""
