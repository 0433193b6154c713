"""The house: imports run one way (commands -> machinery -> sim), and the wheel works on its own."""
import ast
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fwexp.cli import COMMANDS

PACKAGE = Path(__file__).resolve().parent.parent / "fwexp"
# Lower layers never import higher ones; modules of one layer may import each other.
LAYERS = [
    {"fwexp.sim.units", "fwexp.resources"},
    {"fwexp.sim"},
    {"fwexp.envs"},
    {"fwexp.controllers", "fwexp.eval", "fwexp.rl", "fwexp.validation"},  # the machinery (ARCHITECTURE.md): a
                                                                        # policy flies through rl's numpy actor
    {"fwexp.config"},
    {"fwexp.cli", *(f"fwexp.{name}" for name in COMMANDS), "fwexp.__main__", "fwexp.grid",
     "fwexp.tuning"},  # the tune command's machinery: its PPO trials are train runs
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


def fwexp_imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] if node.module != "fwexp" else [f"fwexp.{a.name}" for a in node.names]
            yield from (n for n in names if n.startswith("fwexp.") and n != "fwexp.__version__")
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("fwexp."))


def test_imports_run_downward_only():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "conf" in path.relative_to(PACKAGE).parts:
            continue
        here = module_name(path)
        for target in fwexp_imports(path):
            if target == "fwexp.ENV_ID" or target.startswith(here):
                continue
            if layer(target) > layer(here):
                upward.append(f"{here} imports {target}")
    assert upward == []


def test_no_import_reaches_a_command_from_below():
    commands = {f"fwexp.{name}" for name in COMMANDS}
    for path in PACKAGE.rglob("*.py"):
        here = module_name(path)
        if layer(here) < len(LAYERS) - 1:
            assert not commands & set(fwexp_imports(path)), here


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


def test_keyword_defaults_equal_the_yaml():
    """Without Hydra the env takes its keyword defaults; they must say what conf/ says."""
    import inspect

    import yaml

    import fwexp
    from fwexp.envs import attitude, rewards
    from fwexp.envs import task as task_module  # the task holds the Table I ranges
    from fwexp.resources import CONF_DIR

    task = yaml.safe_load((CONF_DIR / "task" / "attitude.yaml").read_text())
    reward = yaml.safe_load((CONF_DIR / "reward" / "paper.yaml").read_text())
    defaults = {k: p.default for k, p in inspect.signature(attitude.AttitudeEnv).parameters.items()}
    for key, value in task.items():
        if key in ("initial", "setpoint"):
            continue
        found = defaults[key]
        assert (list(found) if isinstance(found, tuple) else found) == value, key
    as_ranges = {k: None if v is None else tuple(v) for k, v in task["initial"].items()}
    assert task_module.TABLE1_INITIAL == as_ranges
    setpoint = {k: None if v is None else tuple(v) for k, v in task["setpoint"].items()
                if k in task_module.TABLE1_SETPOINT}
    assert task_module.TABLE1_SETPOINT == setpoint
    options = {k: tuple(v) if isinstance(v, list) else v for k, v in task["setpoint"].items()
               if k in task_module.SETPOINT_OPTIONS}
    assert task_module.SETPOINT_OPTIONS == options
    assert rewards.PAPER_MU == reward["mu"] and rewards.PAPER_LAMBDA == reward["lam"]
    assert fwexp.EPISODE_STEPS == round(task["episode_s"] * task["control_hz"])
