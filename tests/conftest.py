"""Fixtures shared by the tests: the guard of the repository's run dirs, the tuning tests' sweep."""
from pathlib import Path

import pytest
import yaml

REPO_DIR = Path(__file__).resolve().parents[1]
# Hydra run dirs as the default paths lay them out (conf/paths/default.yaml): a run, a multirun's
# cell, a named grid's cell. Runs someone put elsewhere on purpose (hydra.run.dir=outputs/exp/...) are not a test's.
DEFAULT_RUN_DIRS = ("outputs/*/*/*", "multirun/*/*/*/*", "multirun/grid/*/*")


def _runs_in_repo() -> set[str]:
    """The Hydra run dirs (folders holding .hydra/) on the default paths inside the repository."""
    return {str(p.parent.relative_to(REPO_DIR)) for pattern in DEFAULT_RUN_DIRS
            for p in REPO_DIR.glob(f"{pattern}/.hydra")}


# The tests marked `slow`: `make test` (the README's command) leaves them out, `make test-slow`
# runs them, CI runs both. Each took 8 s or more on the 2 shared cores measured (setup included: a
# module fixture counts for its first test, so every test of an expensive fixture is listed);
# together about two thirds of the time of the whole suite. By file, then test function (every
# parametrisation of it).
SLOW = {
    "test_cli_paths.py": ("test_a_train_run_goes_under_outputs_train_where_tensorboard_looks",  # 26 s
                          "test_a_ppo_study_takes_its_trial_budget_from_the_command_line"),  # 20 s
    "test_evaluate.py": ("test_same_seed_same_numbers_other_seed_other_numbers",),  # 11 s
    "test_evaluate_ppo.py": ("test_ppo_evaluates_with_two_workers_within_a_timeout",),  # 22 s
    "test_export.py": ("test_exported_actions_match_the_sb3_policy_on_1000_flown_observations",  # fixture: 21 s
                       "test_the_exported_files_take_any_batch_and_stay_in_bounds",
                       "test_each_model_file_carries_its_layout", "test_parity_would_catch_a_missing_normalisation",
                       "test_a_failed_parity_exits_1_and_leaves_the_run_dir_alone", "test_bad_export_input_is_one_line",
                       "test_the_layout_rebuilds_every_observation_and_command_from_jsbsim",
                       "test_a_run_dir_whose_model_does_not_load_is_one_line_before_any_run_dir",
                       "test_a_checkpoint_exports_beside_the_final_model",
                       "test_evaluate_flies_the_export_as_it_flies_the_run",  # 2 x 2 evaluations: 15 s
                       "test_a_crafted_zip_exports_and_its_pickle_never_runs"),
    "test_grid.py": ("test_the_grid_writes_one_dir_per_cell_named_by_its_values",  # fixture: 71 s
                     "test_a_grid_run_again_skips_finished_cells_and_resumes_cut_ones",  # 23 s
                     "test_a_cell_dir_of_another_config_is_refused_and_kept",
                     "test_report_aggregates_the_grid_into_mean_and_std"),
    "test_house.py": ("test_an_installed_wheel_flies_from_another_directory",),  # 13 s
    "test_paper_page.py": ("test_make_paper_smoke_runs_every_step_and_writes_the_tables",),  # 51 min at load 11
    "test_perturb.py": ("test_a_policy_file_flies_a_randomly_perturbed_aircraft_of_its_type",  # 14 s
                        "test_report_tables_and_plots_metrics_against_the_perturbation"),  # 14 s
    "test_replay_browser.py": ("test_the_page_loads_with_no_console_error_and_the_slider_moves_the_attitude",  # fixtures: 10 s
                               "test_play_advances_the_time_shown", "test_a_link_to_a_moment_opens_there"),
    "test_render.py": ("test_evaluate_writes_a_video_of_each_controller",),  # 20 s
    "test_report.py": ("test_report_from_two_runs_has_tables_reference_rows_and_figures",  # fixture: 18 s
                       "test_report_finds_runs_below_a_multirun_dir_and_defaults_to_its_run_dir",
                       "test_tuning_runs_are_left_out_unless_asked", "test_reference_rows_sit_beside_steps_runs"),
    "test_train.py": ("test_a_shrunk_train_writes_every_file",  # fixture: 36 s
                      "test_tensorboard_holds_the_extra_tags", "test_policy_yaml_flies_in_evaluate_and_a_task_mismatch_is_one_line",
                      "test_a_moved_run_dir_keeps_its_policy_file_working",
                      "test_mlp_option_trains_on_the_flat_observation",  # 19 s
                      "test_sigint_saves_a_checkpoint_and_resume_finishes_the_budget"),  # 34 s
    "test_tune.py": ("test_a_short_study_writes_best_gains_and_resumes",  # 21 s
                     "test_same_seed_same_study",  # 17 s
                     "test_best_gains_file_is_taken_by_evaluate_with_one_override",  # 10 s
                     "test_sqlite_storage"),  # 8 s
    "test_tune_ppo.py": ("test_a_short_study_keeps_each_trial_and_writes_the_winner",  # fixture: 20 s
                         "test_any_stored_trial_is_recreated_by_the_converter",
                         "test_the_winner_trains_from_one_override",  # 19 s
                         "test_two_local_processes_share_one_journal_study",  # 23 s
                         "test_workers_as_submitit_jobs_share_one_study",  # 21 s
                         "test_a_poor_trial_is_pruned_at_its_first_evaluation_after_the_warmup"),  # 13 + 6 s
    "test_tune_workers.py": ("test_a_killed_worker_loses_nothing",),  # PostgreSQL and killed workers: minutes
}


@pytest.hookimpl(tryfirst=True)  # before `-m 'not slow'` deselects by marker
def pytest_collection_modifyitems(config, items):
    for item in items:
        names = SLOW.get(item.path.name, ())
        if getattr(item, "originalname", item.name) in names:
            item.add_marker(pytest.mark.slow)
    for module in {item.module for item in items if item.path.name in SLOW}:
        gone = [n for n in SLOW[Path(module.__file__).name] if not hasattr(module, n)]
        if gone:  # a renamed test would silently join the default suite
            raise pytest.UsageError(f"tests/conftest.py SLOW names tests that do not exist: {', '.join(gone)}")


@pytest.fixture(scope="session", autouse=True)
def repository_run_dirs_untouched():
    """Tests write in their tmp dirs only: a run dir a test leaves in the repository (a command run
    on the default paths from the repository) fails the session, naming it."""
    before = _runs_in_repo()
    yield
    new = sorted(_runs_in_repo() - before)
    if new:
        pytest.fail(f"tests wrote into the repository: {', '.join(new)} (give them tmp_path: hydra.run.dir= or a cwd)")


@pytest.fixture
def tiny_ppo_sweep(tmp_path):
    """sweeps/ppo.yaml's kinds of entries with a budget of seconds: 1024 timesteps, one env,
    2 s episodes, one evaluation flight every 512 timesteps."""
    from fwexp.tuning.space import load_sweep

    sweep = load_sweep("sweeps/ppo.yaml")
    sweep["budget"] = {"timesteps": 1024, "eval_every_steps": 512, "eval_episodes": 1}
    # the start (trial 0) must lie in the narrowed ranges
    sweep["trial_overrides"] += ["algo.n_envs=1", "task.episode_s=2", "algo.ppo.n_epochs=1", "algo.ppo.n_steps=256",
                                 "algo.ppo.batch_size=64"]
    sweep["params"]["algo.ppo.n_steps"] = {"pow2": [8, 9]}
    sweep["params"]["algo.ppo.batch_size"] = {"pow2": [6, 7]}
    sweep["params"]["algo.ppo.n_epochs"] = {"int": [1, 2]}
    path = tmp_path / "tiny_ppo.yaml"
    path.write_text(yaml.safe_dump(sweep, sort_keys=False))
    return path
