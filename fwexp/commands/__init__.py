"""The commands of ``python -m fwexp``: one thin module each, and :data:`COMMANDS`, the one
registry naming them. No command imports another, and nothing below imports one.

A command module ``fwexp.commands.<name>`` defines ``run(cfg, out_dir)`` and ``check(cfg, env)``
(raises ``ValueError`` naming the key), and where it needs them ``prepare(cfg)`` (adjusts a
composed config before both) and ``check_overrides(list)`` (on the raw overrides, before
composing). The registry holds only what ``--help`` and the argument sugar need; a command's
module is imported when that command runs, so ``python -m fwexp report`` never loads torch.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Callable

from fwexp.schemas import SCHEMAS


@dataclass(frozen=True)
class Command:
    """A command: its name, help line, the key of ``run``'s result a sweeper optimises, and the
    key a bare word after the command sets; its callables come from its module, on first use."""

    name: str
    help: str
    metric: str | None = None  # dotted key into run()'s dict, e.g. "success.all"
    word_key: str | None = None  # a bare word right after the command sets this key: `bench train`

    @property
    def schema(self) -> type:
        return SCHEMAS[self.name]

    @property
    def module(self) -> ModuleType:
        return importlib.import_module(f"{__name__}.{self.name}")

    @property
    def run(self) -> Callable[[Any, Any], Any]:
        return self.module.run

    @property
    def check(self) -> Callable[[Any, Any], None]:  # (cfg, the env built from it or None)
        return self.module.check

    @property
    def prepare(self) -> Callable[[Any], None] | None:
        return getattr(self.module, "prepare", None)

    @property
    def check_overrides(self) -> Callable[[list], None] | None:
        return getattr(self.module, "check_overrides", None)


COMMANDS: dict[str, Command] = {c.name: c for c in (
    Command("train", "PPO learns an attitude controller (μ shrinking on airspeed; reward=shaped: fixed μ; "
                     "reward=curriculum: the paper's μ curriculum): model.zip, policy.yaml, tb/",
            metric="final.ppo.success.all"),
    Command("evaluate", "fly a controller through a scenario set: metrics.json, episodes.csv, plots",
            metric="success.all"),
    Command("tune", "Optuna tunes the PID gains (target=pid) or PPO (target=ppo): best_pid.yaml, best_ppo.yaml",
            metric="best_value"),
    Command("report", "Bøhn-format tables from evaluate runs, beside the published numbers"),
    Command("bench", "speed of the env against raw JSBSim (bench env), of PPO training (bench train), "
                     "of flying a policy (bench eval)", word_key="bench.target"),
    Command("envelope", "the pitch range an aircraft holds at each airspeed: envelope.json, envelope.png"),
    Command("export", "a trained policy as ONNX/TorchScript with its observation layout, parity-checked in JSBSim",
            word_key="export.run"),
)}
