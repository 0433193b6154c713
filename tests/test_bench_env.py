"""``python -m fwexp bench`` (bench.target=env): real JSBSim, shrunk to seconds, as a user types it
from a folder outside the repo (default run dir)."""
import json

import pytest

from fwexp.cli import main


def test_shrunk_env_bench_writes_its_ratios_under_the_default_run_dir(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "bench.steps=300", "bench.repeats=1", "bench.env_counts=[1,2]",
                 "bench.wind=[calm,moderate]"]) == 0
    found = list((tmp_path / "outputs").rglob("bench.json"))
    assert len(found) == 1, found
    r = json.loads(found[0].read_text())
    raw = r["raw_jsbsim_control_steps_per_s"]
    assert raw > 0 and r["memory_per_env_mb"] > 0 and list(r["envs_per_process"]) == ["1", "2"]
    for wind in ("calm", "moderate"):
        e = r["env"][wind]
        assert e["steps_per_s"] == pytest.approx(e["ratio_to_raw"] * raw)
        # over 300 steps on a shared machine the ratios are noise (2.85 beside two trainings): no bound on
        # a timing here (speed lives in docs/BENCHMARKS.md); their arithmetic is the isolated test below's
        assert e["ratio_to_raw"] > 0 and e["ratio_to_raw_same_wind"] > 0, (wind, e)
        assert e["reset_ms"] > 0
    out = capsys.readouterr().out
    assert "to raw in the same air" in out and "moderate" in out


def test_the_env_bench_reads_each_ratio_as_the_env_over_its_raw_loop(monkeypatch):
    """The timings isolated (fixed rates): each ratio is the env's steps/s over that raw loop's, as measured."""
    from fwexp import config, speed

    rates = {"raw": 40000.0, "env": 24000.0, "raw_in_wind": 30000.0}
    monkeypatch.setattr(speed, "memory_per_env_mb", lambda cfg: 1.0)
    monkeypatch.setattr(speed, "raw_control_steps_per_s", lambda cfg, steps: rates["raw"])
    monkeypatch.setattr(speed, "env_steps_per_s", lambda cfg, wind, n_envs, steps: rates["env"] / n_envs)
    monkeypatch.setattr(speed, "raw_in_wind_control_steps_per_s", lambda cfg, wind, steps: rates["raw_in_wind"])
    monkeypatch.setattr(speed, "reset_ms", lambda cfg, wind: 5.0)
    cfg = config.compose("bench", ["bench.wind=[moderate]", "bench.env_counts=[1,4]"])
    r = speed.measure(cfg)
    e = r["env"]["moderate"]
    assert r["raw_jsbsim_control_steps_per_s"] == 40000.0 and e["steps_per_s"] == pytest.approx(24000.0)
    assert e["ratio_to_raw"] == pytest.approx(0.6) and e["ratio_to_raw_same_wind"] == pytest.approx(0.8)
    assert r["envs_per_process"] == {"1": 24000.0, "4": 6000.0}
