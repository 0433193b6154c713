"""What the figures show and how the report labels rows: success bands, titles naming the
flight, learning curves of short runs, a compared controller's row."""
import json
import re
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from fwexp.cli import main
from fwexp.eval import cells, plots

FACTORY = "test_evaluate:build_proportional"  # the stub controller of tests/test_evaluate.py
ONE_FLIGHT = {"scenarios": [{"name": "step", "duration_s": 3.0, "initial": {"roll_deg": 20},
                             "setpoints": [{"t_s": 0.0, "roll_deg": -10, "airspeed_mps": 19}]}]}


def flight(name="steps_003", index=3, termination=None):
    """A 2 s flight whose setpoints step at 1 s: roll 10 -> -10 deg, pitch 0 -> 4 deg, airspeed 18 -> 21 m/s."""
    t_s = np.linspace(0.0, 2.0, 21)
    late = t_s >= 1.0
    setpoints = np.column_stack([np.where(late, -10.0, 10.0), np.where(late, 4.0, 0.0), np.where(late, 21.0, 18.0)])
    states = setpoints + 1.0
    return SimpleNamespace(name=name, index=index, termination=termination, t_s=t_s, setpoints=setpoints,
                           states=states, actions=np.zeros((20, 3)), state_names=("roll_deg", "pitch_deg", "airspeed_mps"),
                           action_names=("aileron", "elevator", "throttle"), perturb={})


LABELS = {"aircraft": "x8", "wind": "severe", "scenarios": "steps", "perturb": {"mass": 1.2}}


@pytest.mark.parametrize("series", [[("ppo", flight())], [("ppo", flight()), ("pid_tuned", flight())]])
def test_the_fixed_layout_keeps_every_text_in_the_figure_and_clear_of_the_title(series):
    """Training's figure (fixed margins, no layout solver): nothing cut off, nothing under the
    two-line title, no panel's labels on the next panel."""
    title = plots.flight_title(series, LABELS, timesteps=1_200_000)
    fig = plots.tracking_figure(series, title, fixed=True)
    fig.set_dpi(80)
    fig.canvas.draw()
    renderer, box = fig.canvas.get_renderer(), fig.bbox
    drawn = [ax.get_tightbbox(renderer) for ax in fig.axes] + [fig._suptitle.get_window_extent(renderer)]
    for ext in drawn:  # axes with their tick labels, axis labels and legends; the title
        assert box.x0 <= ext.x0 and ext.x1 <= box.x1 and box.y0 <= ext.y0 and ext.y1 <= box.y1, ext
    title_bottom = fig._suptitle.get_window_extent(renderer).y0
    assert all(ax.get_tightbbox(renderer).y1 < title_bottom for ax in fig.axes)
    for upper, lower in zip(fig.axes, fig.axes[1:]):
        assert lower.get_tightbbox(renderer).y1 <= upper.get_window_extent(renderer).y0 + 1


def test_each_tracked_channel_carries_its_success_band_around_the_setpoint():
    fig = plots.tracking_figure([("ppo", flight())], "title")
    f = flight()
    for ax, (state, _), (band, unit) in zip(fig.axes, plots.PANELS, ((5.0, "deg"), (5.0, "deg"), (2.0, "m/s"))):
        (shaded,) = [c for c in ax.collections if c.get_label().startswith(plots.BAND_LABEL)]
        assert shaded.get_label() == f"{plots.BAND_LABEL} ±{band:g} {unit}"
        xy = np.concatenate([p.vertices for p in shaded.get_paths()])
        j = [s for s, _ in plots.PANELS].index(state)
        for t in (0.5, 1.5):  # before and after the step: the band moves with the setpoint
            at = xy[np.isclose(xy[:, 0], t)]
            sp = f.setpoints[np.isclose(f.t_s, t), j][0]
            assert at[:, 1].min() == pytest.approx(sp - band) and at[:, 1].max() == pytest.approx(sp + band)


def test_a_title_names_controllers_scenario_aircraft_perturbation_wind_and_early_ends():
    series = [("ppo", flight(termination="pitch_limit")), ("pid_tuned", flight())]
    title = plots.flight_title(series, LABELS)
    assert title == ("ppo vs pid_tuned — steps_003 (#3)\n"
                     "x8 (mass 1.2), wind severe, set steps, ended early: ppo: pitch_limit")
    assert "at 57,344 timesteps" in plots.flight_title(series[:1], LABELS, timesteps=57344)
    assert "x8 (nominal)" in plots.flight_title(series, {**LABELS, "perturb": None})


def test_evaluate_titles_its_plots_with_the_controller_wind_aircraft_and_perturbation(tmp_path, monkeypatch):
    titles = []
    draw = plots.tracking_figure
    monkeypatch.setattr(plots, "tracking_figure", lambda series, title: titles.append(title) or draw(series, title))
    flights = tmp_path / "one.json"
    flights.write_text(json.dumps(ONE_FLIGHT))
    out = tmp_path / "run"
    assert main(["evaluate", f"eval.scenario_file={flights}", "wind=light", "aircraft.perturb.mass=1.2",
                 f"eval.controller_factory={FACTORY}", "eval.label=prop", "eval.compare=[pid]", "eval.progress=false",
                 "eval.plots=1", f"hydra.run.dir={out}"]) == 0
    assert titles == ["prop vs pid — step (#0)\nx8 (mass 1.2), wind light, set one"]
    assert [p.name for p in (out / "plots").glob("*.png")] == ["000_step.png"]


def curve(steps, values):
    return np.array(steps, dtype=float), np.array(values, dtype=float)


def test_learning_curves_of_short_runs_mark_every_point_and_keep_the_eval_panel():
    # two seeds of a run too short for a periodic evaluation: one rollout logged each
    runs = [{"tracking/abs_err_roll_deg": curve([8192], [v])} for v in (3.0, 5.0)]
    fig = plots.learning_curves_figure([("ppo reward=shaped", runs)])
    assert [ax.get_ylabel() for ax in fig.axes] == [label for _, label in plots.CURVE_PANELS]
    eval_ax, roll_ax = fig.axes[0], fig.axes[1]
    assert not eval_ax.lines and "no run logged eval/success_all" in eval_ax.texts[0].get_text()
    (line,) = [ln for ln in roll_ax.lines if ln.get_label().startswith("ppo")]
    assert line.get_marker() == "o" and list(line.get_ydata()) == [4.0]
    assert any(len(c.get_segments()) for c in roll_ax.collections)  # the ± std of a lone point: an error bar


def test_learning_curves_draw_the_periodic_evaluation():
    runs = [{"eval/success_all": curve([57344, 106496], [0.2, 0.6]), "tracking/abs_err_roll_deg": curve([8192], [3.0])}]
    eval_ax = plots.learning_curves_figure([("cell", runs)]).axes[0]
    (line,) = eval_ax.lines
    assert list(line.get_xdata()) == [57344, 106496] and line.get_marker() == "o" and not eval_ax.texts
    assert plots.learning_curves_figure([("cell", [{}])]) is None


def hydra_run(path, overrides_, controller="ppo"):
    (path / ".hydra").mkdir(parents=True)
    (path / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides_))
    (path / "metrics.json").write_text(json.dumps({"controller": controller}))
    return path


def test_a_compared_controller_is_labelled_by_what_it_flew_not_by_the_run_it_was_flown_beside(tmp_path):
    train = hydra_run(tmp_path / "train", ["reward=curriculum", "wind=severe", "policy.log_std_init=-2",
                                           "train.final_eval.episodes=4", "train.final_eval.compare=[pid_tuned]"])
    other = hydra_run(tmp_path / "eval", ["controller.file=/runs/a/policy.yaml", "wind=calm"])
    rows = [{"dir": train, "controller": "ppo"}, {"dir": train / "compare" / "pid_tuned", "controller": "pid_tuned"},
            {"dir": other, "controller": "ppo"}]
    cells.label_cells(rows)
    assert rows[0]["cell"] == ("reward=curriculum,wind=severe,policy.log_std_init=-2,train.final_eval.episodes=4,"
                               "train.final_eval.compare=[pid_tuned]")
    assert rows[1]["cell"] == "wind=severe,train.final_eval.episodes=4" and rows[1]["compared_with"] == "ppo"
    assert "compared_with" not in rows[0] and rows[2]["cell"] == "controller.file=/runs/a/policy.yaml,wind=calm"


def test_the_rows_of_a_further_final_set_belong_to_their_train_run(tmp_path):
    """train.final_eval.also writes <run>/<set>/metrics.json and <set>/compare/<label>/."""
    run = hydra_run(tmp_path / "train", ["wind=severe", "reward=curriculum", "train.final_eval.also=[heldout]"])
    hydra_run(tmp_path / "other", ["wind=calm"])
    (run / "heldout").mkdir()
    (run / "heldout" / "metrics.json").write_text(json.dumps({"controller": "ppo"}))
    rows = [{"dir": run / "heldout", "controller": "ppo"},
            {"dir": run / "heldout" / "compare" / "pid_tuned", "controller": "pid_tuned"},
            {"dir": tmp_path / "other", "controller": "ppo"}]
    cells.label_cells(rows)
    assert [cells.run_dir(r["dir"]) for r in rows[:2]] == [run, run]
    assert rows[0]["cell"] == "wind=severe,reward=curriculum,train.final_eval.also=[heldout]"
    assert "compared_with" not in rows[0]
    assert rows[1]["cell"] == "wind=severe" and rows[1]["compared_with"] == "ppo"


def test_report_labels_a_compared_controller_as_itself(tmp_path):
    """The issue's case: a run flying one controller beside another, reported with a second run."""
    flights = tmp_path / "one.json"
    flights.write_text(json.dumps(ONE_FLIGHT))
    common = [f"eval.scenario_file={flights}", "eval.progress=false", "eval.plots=0"]
    beside = tmp_path / "beside"
    assert main(["evaluate", *common, f"eval.controller_factory={FACTORY}", "eval.label=prop", "eval.compare=[pid]",
                 f"hydra.run.dir={beside}"]) == 0
    assert main(["evaluate", *common, "wind=light", f"hydra.run.dir={tmp_path / 'alone'}"]) == 0
    out = tmp_path / "report"
    assert main(["report", f"runs=[{beside},{tmp_path / 'alone'}]", f"report.out={out}",
                 f"hydra.run.dir={tmp_path / 'h'}"]) == 0
    controllers = {re.sub(r"\s+", " ", ln.split(" | ")[1]): ln.split(" | ")[-1]
                   for ln in (out / "report.md").read_text().splitlines() if ln.startswith("| ") and "**" in ln}
    compared = next(c for c, link in controllers.items() if "compare/pid" in link)
    assert compared == "**pid** (beside prop)"  # not the overrides that chose prop
    assert any("eval.label=prop" in c for c in controllers)  # the run's own row keeps them
