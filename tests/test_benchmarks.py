"""The efficacy benchmark: its --quick smoke run (CI) runs every arm and writes its table and plot; its runs file
is resumed only for the same job and the same arms."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))


def test_curriculum_efficacy_quick(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "curriculum_efficacy.py"), "--quick", "--out", str(tmp_path)],
        cwd=ROOT,
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
        capture_output=True,
        text=True,
        timeout=1200,  # ~30 s here; machines differ up to 8x
    )
    assert result.returncode == 0, result.stderr[-3000:]
    table = (tmp_path / "curriculum_efficacy.md").read_text()
    for arm in ("uniform", "naive", "gaussian", "adaptive", "learnability", "thompson"):
        assert f"| {arm} | " in table
    report = json.loads((tmp_path / "curriculum_efficacy.json").read_text())
    assert len(report["runs"]) == 6 and all(len(run["curve"]) == 4 for run in report["runs"])  # steps 0, 10, 20, 30
    assert all(0.0 <= run["frac_reward_zero_std"] <= 1.0 for run in report["runs"])
    assert (tmp_path / "curriculum_efficacy.png").stat().st_size > 10000


def test_the_runs_file_is_resumed_only_for_the_same_job_and_arm_settings(tmp_path):
    efficacy = pytest.importorskip("curriculum_efficacy")
    path, job = tmp_path / "runs.jsonl", {"setting": "smollm2", "steps": 40}
    arms = {"thompson-prior2": {"curriculum": "thompson", "curriculum_prior_strength": 2.0}}
    assert efficacy.finished_runs(path, job, arms.get) == []  # a new file, headed by the job
    with open(path, "a") as f:
        f.write(json.dumps({"arm": "thompson-prior2", "arm_config": arms["thompson-prior2"], "seed": 0}) + "\n")
    assert [r["seed"] for r in efficacy.finished_runs(path, job, arms.get)] == [0]
    with pytest.raises(SystemExit, match="differs in \\['steps'\\]"):
        efficacy.finished_runs(path, {**job, "steps": 50}, arms.get)
    changed = {"thompson-prior2": {"curriculum": "thompson", "curriculum_prior_strength": 3.0}}
    with pytest.raises(SystemExit, match="arm 'thompson-prior2' \\(seed 0\\) run with .*2.0.* now .*3.0"):
        efficacy.finished_runs(path, job, changed.get)
