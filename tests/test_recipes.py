"""The recipes run end to end on their embedded defaults (offline, CPU)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parent.parent


def run_recipe(script, *args, timeout=300):
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(
        [sys.executable, str(ROOT / "recipes" / script), *args], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=timeout,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    return result.stdout


def test_text_curriculum_recipe_runs_two_steps(tmp_path):
    config = ROOT / "recipes" / "configs" / "tiny-cpu" / "grpo" / "config_text.yaml"
    out = run_recipe("grpo_text_curriculum.py", "--config", str(config), "--max_steps", "2", "--logging_steps", "1",
                     "--output_dir", str(tmp_path), "--num_rows", "64")
    assert "Trained 2 steps with curriculum='gaussian'" in out
    assert "curriculum/mu: 0.00 -> 1.00" in out
    assert (tmp_path / "model.safetensors").exists()
