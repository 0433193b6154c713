"""Every option of every config group composes and builds; bad input fails in one line."""
import pytest
from fwexp import cli, config, schemas
from fwexp.envs import make_env
from fwexp.resources import CONF_DIR, group_options

ENV_GROUPS = ("aircraft", "task", "wind", "reward")


def compose_cfg(overrides=(), name="bench"):
    return cli.compose_config(name, overrides)


@pytest.mark.parametrize("group,option", [(g, o) for g in ENV_GROUPS for o in group_options(g)])
def test_every_option_composes_and_flies(group, option):
    cfg = compose_cfg([f"{group}={option}"])
    cli.validate(cfg, "bench")
    env = make_env(config.env_kwargs(cfg))
    env.reset(seed=0)
    for _ in range(20):
        env.step(env.action_space.sample())
    env.close()


@pytest.mark.parametrize("group,option", [(g, o) for g in ("aircraft", "task", "wind") for o in group_options(g)])
def test_an_option_loaded_by_name_is_what_hydra_composes(group, option):
    """Without Hydra the env loads its parts by name (fwexp.resources.load_option): the same
    mapping, defaults lists applied (gusty composes moderate; task train composes attitude)."""
    from fwexp.resources import load_option

    assert load_option(group, option) == config.compose_option(group, option)


def test_every_group_has_options():
    for group in ENV_GROUPS:
        assert group_options(group), group


@pytest.mark.parametrize("overrides,expected", [
    (["aircraft=b52"], "unknown aircraft 'b52' (allowed: c172p, x8)"),
    (["wind=hurricane"], "unknown wind 'hurricane' (allowed: calm, constant, gusty, light, moderate, pyfly_light, "
                          "pyfly_moderate, pyfly_severe, severe)"),
    (["task.foo=1"], "task.foo"),
    (["reward.mu.yaw=1"], "reward.mu.yaw"),
    (["task.sim_hz=fast"], "task.sim_hz"),
    (["reward.mu.roll=0"], "reward.mu.roll must be finite and > 0"),
    (["reward.lam.pitch=-0.5"], "reward.lam.pitch must be finite and >= 0"),
    (["reward.band=-1"], "reward.band must be finite and >= 0"),
    (["task.error_avg_s=0"], "task.error_avg_s must be >= the control step 0.01 s (got 0.0)"),
    (["task.initial.roll_deg=[30,-30]"], "task.initial.roll_deg: min 30.0 > max -30.0"),
    (["task.sim_hz=250"], "task.sim_hz (250) must be a multiple of control_hz (100)"),
    (["task.sim_hz=450"], "must be a multiple"),
])
def test_bad_config_is_one_line_naming_the_key(overrides, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["bench", *overrides]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert expected in err
    assert not (tmp_path / "outputs").exists()  # nothing was started


def test_unknown_command_is_refused(capsys):
    assert cli.main(["fly"]) == 2
    assert "unknown command 'fly'" in capsys.readouterr().err


def test_reward_band_reaches_the_env():
    env = make_env(config.env_kwargs(compose_cfg(["reward.band=0.2"])))
    assert env.unwrapped.reward.band == 0.2
    env.close()
    env = make_env(config.env_kwargs(compose_cfg()))
    assert env.unwrapped.reward.band == 0.0  # off unless asked for
    env.close()


def test_env_kwargs_are_plain_python():
    kwargs = config.env_kwargs(compose_cfg(["wind=gusty"]))
    def plain(x):
        return isinstance(x, (int, float, str, bool, type(None))) or (
            isinstance(x, (list, dict)) and all(plain(v) for v in (x.values() if isinstance(x, dict) else x)))
    assert plain(kwargs)


@pytest.mark.parametrize("group,option", [("controller", o) for o in group_options("controller") if o != "ppo"]
                         + [("scenarios", o) for o in group_options("scenarios")])
def test_every_evaluate_option_composes_and_validates(group, option):
    cfg = compose_cfg([f"{group}={option}"], name="evaluate")
    cli.validate(cfg, "evaluate")  # builds the env and the controller


def test_ppo_without_checkpoint_is_refused_in_one_line(capsys):
    assert cli.main(["evaluate", "controller=ppo"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "checkpoint" in err


@pytest.mark.parametrize("argv,expected", [
    (["bench", "bench.wind=[hurricane]"], "bench.wind: unknown ['hurricane']"),
    (["bench", "bench.steps=-5"], "bench.steps must be >= 1"),
    (["bench", "bench.env_counts=[0]"], "bench.env_counts"),
    (["evaluate", "eval.workers=-2"], "eval.workers must be >= 1"),
    (["evaluate", "eval.plots=-1"], "eval.plots must be >= 0"),
    (["evaluate", "eval.episodes=0"], "eval.episodes must be >= 1"),
])
def test_command_checks_are_one_line(argv, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err


def test_every_value_of_a_sweep_is_checked_before_hydra_starts(tmp_path, capsys):
    argv = ["evaluate", "-m", "wind=calm,hurricane", "eval.episodes=1", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    assert cli.main(argv) == 2
    assert "unknown wind 'hurricane'" in capsys.readouterr().err
    assert not (tmp_path / "sweep").exists()


def test_a_small_multirun_flies_every_value(tmp_path):
    argv = ["evaluate", "-m", "wind=calm,light", "scenarios=paper_steps", "eval.episodes=1", "eval.plots=0",
            "eval.workers=1", "eval.progress=false", f"hydra.sweep.dir={tmp_path}"]
    assert cli.main(argv) == 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == ["wind-calm", "wind-light"]
    assert all((tmp_path / d / "metrics.json").exists() for d in ("wind-calm", "wind-light"))


def test_the_schemas_hold_no_value_of_their_own():
    """Every value lives once, in conf/ (schemas.py's rule): a schema field is MISSING, a nested
    schema, or an open node (``Any`` / an optional schema) that is None until a group fills it."""
    import dataclasses

    from omegaconf import MISSING

    found = [c for c in vars(schemas).values() if dataclasses.is_dataclass(c) and c.__module__ == schemas.__name__]
    own = []
    for schema in found:
        for f in dataclasses.fields(schema):
            nested = f.default_factory is not dataclasses.MISSING and dataclasses.is_dataclass(f.default_factory)
            open_node = f.default is None and (f.type == "Any" or f.type.startswith("Optional[") and
                                               dataclasses.is_dataclass(getattr(schemas, f.type[9:-1], None)))
            if not (f.default is MISSING or nested or open_node):
                own.append(f"{schema.__name__}.{f.name}")
    assert own == []


@pytest.mark.parametrize("name", sorted(schemas.SCHEMAS))
def test_every_command_composes_with_every_value_given(name):
    from omegaconf import OmegaConf

    cfg = cli.compose_config(name, ["export.run=/tmp"] if name == "export" else [])
    assert OmegaConf.missing_keys(cfg) == set()
