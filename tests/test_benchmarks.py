"""The efficacy benchmark's --quick smoke run (CI): it runs every arm and writes its table and plot."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parent.parent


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
