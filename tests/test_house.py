"""The house: imports run one way (commands -> machinery -> sim), the commands are thin rooms of
their own, and the wheel works on its own (docs/ARCHITECTURE.md draws it)."""
import ast
import functools
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fwexp.commands import COMMANDS

PACKAGE = Path(__file__).resolve().parent.parent / "fwexp"
COMMANDS_DIR = PACKAGE / "commands"
MAX_COMMAND_LINES = 250
MAX_ENV_CLASS_LINES = 300
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60  # def line to last line, docstring included
PPO_MODULE = "fwexp.rl.lean_ppo"  # the one module that may reach inside SB3 (issue #33: own the PPO in one place)
# Today's offenders of the rules below, named to shrink to empty (issue #33): a name that no longer
# offends fails its test too, so each list only ever gets shorter.
LONG_MODULES: set[str] = set()
LONG_FUNCTIONS: set[str] = set()
PACKAGE_CIRCLES: list[list[str]] = []
SB3_PRIVATE_OUTSIDE_PPO = {  # module: the private SB3 names it still touches
    "fwexp.nets.policies": {"_build"},  # ActorCriticPolicy._build: the squashed-mean head is made there
}
# Lower layers never import higher ones; modules of one layer may import each other.
LAYERS = [
    {"fwexp.sim.units", "fwexp.resources", "fwexp.errors", "fwexp.rundir"},
    {"fwexp.sim"},
    {"fwexp.envs"},
    {"fwexp.schemas", "fwexp.config"},  # schemas and composing: what a command's config is, below all that reads one
    {"fwexp.nets"},  # a policy's networks: what training builds and flying runs, below both
    {"fwexp.controllers", "fwexp.eval", "fwexp.rl", "fwexp.validation", "fwexp.tuning", "fwexp.speed",
     "fwexp.grid"},  # the machinery (ARCHITECTURE.md)
    {"fwexp.commands"},
    {"fwexp.cli", "fwexp.overrides", "fwexp.precheck", "fwexp.__main__"},  # the front end: argument sugar, precheck, Hydra
]


def layer(module: str) -> int:
    if module == "fwexp":  # the package itself only registers the env (imports nothing of fwexp)
        return 0
    best = None
    for i, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and (best is None or len(name) > best[1]):
                best = (i, len(name))
    if best is None:
        raise AssertionError(f"{module} is in no layer of tests/test_house.py")
    return best[0]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@functools.cache
def modules() -> dict[str, Path]:
    """Every module of the package by name (the bundled conf/ of a wheel build left out)."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py")) if "conf" not in p.relative_to(PACKAGE).parts}


def fwexp_imports(path: Path):
    """The fwexp modules a file imports, at its top or inside a function alike."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            yield from (n for n in names if n.startswith("fwexp.") and n in modules())
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("fwexp."))


def is_command(module: str) -> bool:
    return module.startswith("fwexp.commands.")


def test_imports_run_downward_only():
    upward = []
    for here, path in modules().items():
        for target in fwexp_imports(path):
            if not target.startswith(here) and layer(target) > layer(here):
                upward.append(f"{here} imports {target}")
    assert upward == []


def test_every_command_is_a_module_of_the_commands_package_named_in_the_registry():
    files = {p.stem for p in COMMANDS_DIR.glob("*.py") if p.stem != "__init__"}
    assert files == set(COMMANDS)
    for name, command in COMMANDS.items():
        for role in ("run", "check", "prepare", "check_overrides"):
            fn = getattr(command, role)
            assert fn is None or fn.__module__ == f"fwexp.commands.{name}", (name, role, fn)


def test_no_command_imports_another_and_nothing_below_imports_one():
    found = []
    for here, path in modules().items():
        for target in fwexp_imports(path):
            if is_command(target) and target != here and here not in ("fwexp.cli", "fwexp.commands"):
                found.append(f"{here} imports {target}")
    assert found == []


def test_no_command_module_is_over_the_bar():
    long = {p.name: n for p in COMMANDS_DIR.glob("*.py") if (n := len(p.read_text().splitlines())) > MAX_COMMAND_LINES}
    assert long == {}


def test_the_env_class_is_under_the_bar():
    tree = ast.parse((PACKAGE / "envs" / "attitude.py").read_text())
    (env,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "AttitudeEnv"]
    assert env.end_lineno - env.lineno + 1 < MAX_ENV_CLASS_LINES


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_import_cycles_are_found():
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_there_is_no_import_circle():
    """A module importing another (at its top or in a function) never leads back to itself; a
    package's own ``__init__`` importing its modules is not a circle, a module importing its
    package's ``__init__`` name is left out for that reason."""
    graph = {here: {t for t in fwexp_imports(path) if t != here and not here.startswith(t + ".")}
             for here, path in modules().items()}
    assert import_cycles(graph) == []


def package(module: str) -> str:
    """``fwexp.rl.trainer`` -> ``fwexp.rl``; a top-level module (``fwexp.cli``) is a package of its own."""
    return ".".join(module.split(".")[:2])


def test_there_is_no_circle_between_packages():
    """Packages import one another one way only, function-local imports included: a package
    that needs another's module inside a function still depends on it."""
    graph: dict[str, set[str]] = {}
    for here, path in modules().items():
        for target in fwexp_imports(path):
            if package(target) != package(here) and target != "fwexp":
                graph.setdefault(package(here), set()).add(package(target))
    assert import_cycles(graph) == PACKAGE_CIRCLES


def test_no_module_is_over_the_bar():
    long = {name for name, path in modules().items() if len(path.read_text().splitlines()) > MAX_MODULE_LINES}
    assert long == LONG_MODULES


def test_no_function_is_over_the_bar():
    long = set()
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                    node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES:
                long.add(f"{name}.{node.name}")
    assert long == LONG_FUNCTIONS


@functools.cache
def sb3_private_names() -> frozenset[str]:
    """Every private name SB3 itself defines (``_last_obs``, ``_update_info_buffer``, ``_n_updates``,
    ...), read from the installed release: its methods and the attributes it assigns."""
    import stable_baselines3

    names = set()
    for path in Path(stable_baselines3.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            name = node.name if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else \
                node.attr if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) else ""
            if name.startswith("_") and not name.startswith("__"):
                names.add(name)
    return frozenset(names)


def sb3_private_uses(path: Path) -> set[str]:
    """The private SB3 names a file reads or calls (``x._last_obs``, ``model._anything``, ``from
    stable_baselines3... import _x``); defining a method of the same name is not a use."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = ast.unparse(node.value)
            if node.attr in sb3_private_names() or base == "model" or base.endswith(".model"):
                found.add(node.attr)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("stable_baselines3"):
            found |= {a.name for a in node.names if a.name.startswith("_")}
    return found


def test_sb3_private_names_are_found(tmp_path):
    assert {"_last_obs", "_update_info_buffer", "_n_updates"} <= sb3_private_names()
    sample = tmp_path / "sample.py"
    sample.write_text("from stable_baselines3.common.utils import _private\n"
                      "class C:\n    def _n_updates(self): return self._own\n"
                      "def f(algo, trainer):\n    return algo._last_obs, trainer.model._anything, algo.__dict__\n")
    assert sb3_private_uses(sample) == {"_private", "_last_obs", "_anything"}


def test_nothing_of_sb3s_private_api_outside_the_ppo_module():
    found = {name: uses for name, path in modules().items() if name != PPO_MODULE and (uses := sb3_private_uses(path))}
    assert found == SB3_PRIVATE_OUTSIDE_PPO


def test_architecture_names_every_module_once():
    """docs/ARCHITECTURE.md draws today's tree: one table line for each module that holds code
    (``envs/attitude``, ``__init__`` for the package), and no line for one that is gone."""
    import re

    text = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text()
    named = re.findall(r"^\| `([^`]+)` \|", text, re.M)
    holds_code = {str(path.relative_to(PACKAGE).with_suffix("")) for path in modules().values()
                  if any(not isinstance(n, ast.Expr) for n in ast.parse(path.read_text()).body)}
    assert sorted(named) == sorted(set(named)) and set(named) == holds_code


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out),
                    str(PACKAGE.parent)], check=True, capture_output=True, text=True)
    (path,) = out.glob("fwexp-*.whl")
    return path


def test_the_wheel_carries_the_configs_and_models(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"fwexp/conf/evaluate.yaml", "fwexp/conf/aircraft/x8.yaml", "fwexp/sweeps/pid.yaml",
            "fwexp/sim/aircraft/x8/x8.xml"} <= names


def test_an_installed_wheel_flies_from_another_directory(wheel, tmp_path):
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                   check=True, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}  # ahead of the checkout's editable install
    code = ("import fwexp, gymnasium as gym; assert fwexp.__file__.startswith(%r), fwexp.__file__;"
            "e = gym.make('fwexp/Attitude-v0', aircraft='x8', wind='moderate'); e.reset(seed=0);"
            "e.step(e.action_space.sample()); print('ok')") % str(site)
    run = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr
    argv = [sys.executable, "-m", "fwexp", "evaluate", "eval.episodes=2", "eval.workers=1", "eval.plots=1",
            "eval.progress=false", "hydra.run.dir=run"]
    run = subprocess.run(argv, cwd=work, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    assert (work / "run" / "metrics.json").is_file() and "2 flights" in run.stdout


def test_the_task_and_wind_values_live_in_the_yaml_only():
    """Without Hydra the env takes what it is not given from conf/task/attitude.yaml itself, and
    no task or wind value is written again as a Python keyword default. Two copies remain, held
    equal here: the paper's reward (rewards.PAPER_MU/LAMBDA, what ``reward=None`` flies) and the
    registration's time limit (make_env sets the real one)."""
    import dataclasses
    import inspect

    import yaml

    import fwexp
    from fwexp.envs import attitude, make_env, rewards
    from fwexp.envs import task as task_module
    from fwexp.resources import CONF_DIR
    from fwexp.sim import wind

    task = yaml.safe_load((CONF_DIR / "task" / "attitude.yaml").read_text())
    assert task_module.task_defaults() == task
    env_keys = set(inspect.signature(attitude.AttitudeEnv).parameters)
    assert env_keys == {"aircraft", "wind", "reward", "render_mode", "jsbsim_outputs", "task"} and not set(task) & env_keys
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(task_module.Limits))
    for cls, option in ((wind.Gusty, "gusty"), (wind.ConstantWind, "constant"), (wind.Turbulence, "moderate")):
        keys = set(yaml.safe_load((CONF_DIR / "wind" / f"{option}.yaml").read_text())) - {"_target_", "defaults", "mean"}
        given = {k for k, p in inspect.signature(cls).parameters.items() if p.default is not inspect.Parameter.empty}
        assert not keys & given - {"windspeed_20ft_kt"}, cls  # None there: the named level's MIL-F-8785C value
    env = make_env({"aircraft": "x8"})
    try:
        assert (env.unwrapped.control_hz, env.unwrapped.sim_hz) == (task["control_hz"], task["sim_hz"])
        assert env.spec.max_episode_steps == env.unwrapped.episode_steps == round(task["episode_s"] * task["control_hz"])
        assert env.unwrapped.task.setpoint_ranges["roll_deg"] == tuple(task["setpoint"]["roll_deg"])
    finally:
        env.close()
    reward = yaml.safe_load((CONF_DIR / "reward" / "paper.yaml").read_text())
    assert rewards.PAPER_MU == reward["mu"] and rewards.PAPER_LAMBDA == reward["lam"]
    assert fwexp.EPISODE_STEPS == round(task["episode_s"] * task["control_hz"])

