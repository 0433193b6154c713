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
        # the env's Python comes on top of the same JSBSim runs, so about 0.3-0.7 of either raw loop; over
        # 300 steps (milliseconds) on a loaded machine the ratios are noisy, and above 1 is possible (a fresh
        # FDM's first runs are cold). A ratio in the wrong unit (per JSBSim step) or inverted is 5x off or more.
        assert 0.05 < e["ratio_to_raw"] < 2.0 and 0.05 < e["ratio_to_raw_same_wind"] < 2.0, (wind, e)
        assert e["reset_ms"] > 0
    out = capsys.readouterr().out
    assert "to raw in the same air" in out and "moderate" in out
