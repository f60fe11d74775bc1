"""The recipes run end to end on their embedded defaults (offline, CPU); every config parses."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import two_processes
from factory import text_tokenizer, tiny_vlm
from trl import ModelConfig, SFTConfig, TrlParser

from trl_curriculum import CurriculumGRPOConfig
from trl_curriculum.cli import main as trl_curriculum_main
from trl_curriculum.offline import build_causal_lm

ROOT = Path(__file__).parent.parent
RECIPES = ROOT / "recipes"
sys.path.insert(0, str(RECIPES))

from grpo_citynav import GRPOCityNavArguments  # noqa: E402
from grpo_reasoning_gym import ReasoningGymArguments  # noqa: E402
from grpo_text_curriculum import TextCurriculumScriptArguments  # noqa: E402
from sft_citynav import SFTCityNavArguments  # noqa: E402


def run(command, timeout=600, cwd=ROOT):
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-4000:]
    return result.stdout


def test_text_curriculum_recipe_trains_and_resumes_from_a_checkpoint(tmp_path):
    base = [
        sys.executable,
        str(RECIPES / "grpo_text_curriculum.py"),
        "--logging_steps",
        "1",
        "--num_rows",
        "64",
        "--output_dir",
        str(tmp_path),
        "--save_strategy",
        "steps",
        "--save_steps",
        "2",
    ]
    out = run(base + ["--max_steps", "3"])
    assert "Trained 3 steps with curriculum='gaussian'" in out and "curriculum/mu: 0.00 -> 1.00" in out
    assert (tmp_path / "model.safetensors").exists()
    (tmp_path / "checkpoint-3").rename(tmp_path / "first-run-checkpoint-3")  # as if killed after step 2's save
    out = run(base + ["--max_steps", "3", "--resume_from_checkpoint", str(tmp_path / "checkpoint-2")])
    assert "Trained 3 steps" in out
    state = json.loads((tmp_path / "checkpoint-3" / "trainer_state.json").read_text())
    assert [h["step"] for h in state["log_history"] if "loss" in h] == [1, 2, 3]
    # a longer run would stretch the Gaussian's schedule under the resumed steps: refused, naming it
    longer = subprocess.run(
        base + ["--max_steps", "6", "--resume_from_checkpoint", str(tmp_path / "checkpoint-2")],
        capture_output=True,
        text=True,
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
    )
    assert longer.returncode != 0 and "total_steps=3 but this run has 6" in longer.stderr


def test_grpo_citynav_embedded_default_end_to_end(tmp_path, vlm_cache):
    _, _, scorer = tiny_vlm(vlm_cache)  # another model scores SA-DE, with the released script's protocol
    out = run(
        [
            sys.executable,
            str(RECIPES / "grpo_citynav.py"),
            "--output_dir",
            str(tmp_path),
            "--max_steps",
            "3",
            "--eval_limit",
            "3",
            "--tiny_warm_start_steps",
            "0",
            "--synth_episodes",
            "30",
            "--difficulty_model",
            str(scorer),
            "--sade_protocol",
            "released",
        ]
    )
    assert "check that the pipeline works end to end, not that the method does" in out
    assert f"SA-DE scored by {scorer} (released protocol)" in out
    progress = (tmp_path / "difficulty" / "difficulty_progress.jsonl").read_text().splitlines()
    assert "job" in json.loads(progress[0])  # the cache names the job it continues
    assert {json.loads(line)["target_source"] for line in progress[1:]} == {"description"}
    report = tmp_path / "report"
    metrics = json.loads((report / "metrics.json").read_text())
    for split in ("val_seen", "val_unseen"):
        overall = metrics["evaluations"][split]["overall"]
        assert overall["episodes"] == 3 and {"NE", "SR", "OSR", "SPL"} <= overall.keys()
        for baseline in ("baseline: random", "baseline: landmark"):  # rows beside the model's, same episodes
            assert metrics["baselines"][baseline][split]["overall"]["episodes"] == 3
    table = (report / "metrics.md").read_text()
    assert "| val_seen NE↓ |" in table and "| baseline: landmark |" in table
    for plot in ("reward", "success", "mu", "sampled_difficulty", "sampling_drift"):
        assert plot in metrics["plots"] and (report / f"{plot}.png").stat().st_size > 5000
    mu = metrics["training"]["curriculum/mu"]
    assert mu["steps"] == [1, 2, 3] and mu["values"][0] == 0.0 and mu["values"][-1] == 1.0  # exact, per step
    assert {"reward", "format_reward", "goal_accuracy_reward", "frac_reward_zero_std"} <= metrics["training"].keys()
    assert (tmp_path / "difficulty" / "difficulty_progress.jsonl").exists()  # SA-DE ran on the training set
    assert (tmp_path / "model.safetensors").exists() and (tmp_path / "eval" / "episodes_val_seen.jsonl").exists()
    assert (tmp_path / "eval" / "baselines" / "random" / "summary_val_seen.json").exists()


def test_grpo_citynav_warm_start_gives_grpo_something_to_learn_from(tmp_path):
    # the full default (500 warm-start steps, 30 GRPO steps) is measured in the README; here a smaller budget
    run(
        [
            sys.executable,
            str(RECIPES / "grpo_citynav.py"),
            "--output_dir",
            str(tmp_path),
            "--max_steps",
            "4",
            "--tiny_warm_start_steps",
            "300",
            "--eval_splits",
            "[]",
            "--score_difficulty",
            "false",
            "--curriculum",
            "uniform",
        ]
    )
    training = json.loads((tmp_path / "report" / "metrics.json").read_text())["training"]
    assert np.mean(training["format_reward"]["values"]) >= 0.7, training["format_reward"]
    assert np.mean(training["frac_reward_zero_std"]["values"]) < 0.9, training["frac_reward_zero_std"]
    assert max(training["reward"]["values"]) > 0.5


def test_sft_citynav_embedded_default_runs(tmp_path):
    out = run([sys.executable, str(RECIPES / "sft_citynav.py"), "--output_dir", str(tmp_path), "--max_steps", "2"])
    assert "SFT loss" in out and (tmp_path / "model.safetensors").exists()


def test_eval_recipe_with_the_oracle(tmp_path):
    out = run(
        [
            sys.executable,
            str(RECIPES / "eval_citynav.py"),
            "--policy",
            "oracle",
            "--output_dir",
            str(tmp_path),
            "--limit",
            "4",
            "--synth_episodes",
            "12",
        ]
    )
    assert "| baseline: oracle | " in out and "100.00" in out
    assert "protocol strict: 0 episode(s) dropped" in (tmp_path / "report" / "metrics.md").read_text()


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--max_new_tokens", "0"], "--max_new_tokens must be an integer >= 1"),
        (["--max_new_tokens", "-5"], "--max_new_tokens must be an integer >= 1"),
        (["--metres_per_pixel", "nan"], "--metres_per_pixel must be a finite number > 0"),
        (["--metres_per_pixel", "-1"], "--metres_per_pixel must be a finite number > 0"),
        (["--splits", "val_sen"], r"No episodes for split\(s\) \['val_sen'\].*the splits there are"),
    ],
)
def test_eval_recipe_refuses_settings_that_would_mean_nothing(tmp_path, flags, message):
    import eval_citynav

    args, model_args = TrlParser((eval_citynav.EvalCityNavArguments, ModelConfig)).parse_args_and_config(
        ["--policy", "oracle", "--output_dir", str(tmp_path), "--synth_episodes", "4", *flags]
    )
    with pytest.raises(ValueError, match=message):
        eval_citynav.main(args, model_args)
    assert not (tmp_path / "report").exists()


def test_eval_recipe_refuses_to_replace_an_earlier_report(tmp_path):
    import eval_citynav

    parser = TrlParser((eval_citynav.EvalCityNavArguments, ModelConfig))
    base = ["--policy", "oracle", "--output_dir", str(tmp_path), "--synth_episodes", "4", "--limit", "1"]
    eval_citynav.main(*parser.parse_args_and_config(base + ["--splits", "val_seen"]))
    report = (tmp_path / "report" / "metrics.md").read_text()
    with pytest.raises(FileExistsError, match="already holds an earlier evaluation's report"):
        eval_citynav.main(*parser.parse_args_and_config(base + ["--splits", "val_unseen"]))
    assert (tmp_path / "report" / "metrics.md").read_text() == report


def test_two_process_tiny_recipe_completes_and_frees_its_process_group(tmp_path):
    arguments = ["--output_dir", tmp_path / "out", "--max_steps", "2", "--eval_limit", "2"]
    arguments += ["--per_device_train_batch_size", "2", "--num_generations", "2"]
    arguments += ["--tiny_warm_start_steps", "0", "--synth_episodes", "30"]
    ranks = two_processes.launch(
        "distributed_script_worker.py", tmp_path, RECIPES / "grpo_citynav.py", *arguments, port=29534
    )
    assert [r["ended_by"] for r in ranks] == [str(RECIPES / "grpo_citynav.py")] * 2
    assert (tmp_path / "out" / "report" / "metrics.json").exists()


def tiny_grpo_command(tmp_path, reward: str) -> list:
    """``trl-curriculum grpo``'s arguments for 2 gaussian-curriculum steps of a tiny model on 24 rows, rewarded by
    ``reward`` (a dotted path), written under ``tmp_path``."""
    tokenizer = text_tokenizer()
    build_causal_lm(tokenizer).save_pretrained(tmp_path / "model")
    tokenizer.save_pretrained(tmp_path / "model")
    rows = [{"prompt": f"item {i} :", "answer": str(i % 10), "difficulty": (i % 7) / 7} for i in range(24)]
    (tmp_path / "data.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    arguments = ["grpo", "--model_name_or_path", tmp_path / "model", "--dataset_name", tmp_path / "data.jsonl"]
    arguments += ["--reward_funcs", reward, "--curriculum", "gaussian"]
    arguments += ["--output_dir", tmp_path / "out", "--max_steps", "2", "--per_device_train_batch_size", "2"]
    arguments += ["--num_generations", "2", "--max_completion_length", "4", "--use_cpu", "true"]
    return arguments + ["--report_to", "none", "--save_strategy", "no", "--bf16", "false"]


def test_two_process_trl_curriculum_grpo_frees_its_process_group(tmp_path):
    """`trl-curriculum grpo` ends with Trainer.end, which destroys the group while the trainer holds it: the CLI's
    end_process_group, after the trainer is gone, must still free it."""
    arguments = tiny_grpo_command(tmp_path, "trl_curriculum.arithmetic.answer_match_reward")
    ranks = two_processes.launch(
        "distributed_script_worker.py", tmp_path, "-m", "trl_curriculum.cli", *arguments, port=29537
    )
    assert [r["ended_by"] for r in ranks] == ["-m"] * 2
    assert (tmp_path / "out" / "model.safetensors").exists()


def test_a_two_process_refusal_exits_2_with_its_process_group_freed(tmp_path):
    """A refusal in the middle of training (a reward refusing its batch, with the model wrapped for DDP and held by
    the refusal's traceback) frees the group without waiting for the other rank, so that gloo's threads do not run
    into the exit: the refusal reads as one, in its line and in the launcher's summary."""
    arguments = tiny_grpo_command(tmp_path, "factory.refusing_reward")
    message = "refusing_reward: column 'answer' holds strs, not the kind it reads"
    ranks = two_processes.launch(
        "distributed_script_worker.py", tmp_path, "-m", "trl_curriculum.cli", *arguments, port=29538,
        refusal=("trl-curriculum grpo", message),
    )  # fmt: skip
    assert all(r["waited_for_peers"] is False for r in ranks)


CONFIGS = sorted((RECIPES / "configs").rglob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[str(p.relative_to(RECIPES / "configs")) for p in CONFIGS])
def test_every_config_parses_into_the_right_dataclasses(path):
    stage = path.parent.name
    if stage == "sft":
        types = (SFTCityNavArguments, SFTConfig, ModelConfig)
    elif path.name == "config_text.yaml":
        types = (TextCurriculumScriptArguments, CurriculumGRPOConfig, ModelConfig)
    elif "reasoning_gym" in path.name:
        types = (ReasoningGymArguments, CurriculumGRPOConfig, ModelConfig)
    else:
        types = (GRPOCityNavArguments, CurriculumGRPOConfig, ModelConfig)
    # bf16 configs are for GPUs: TrainingArguments refuses them on this CPU machine, so parse them with use_cpu
    script, training, model = TrlParser(types).parse_args_and_config(["--config", str(path), "--use_cpu", "true"])
    assert isinstance(training, types[1]) and isinstance(script, types[0])
    if "Qwen2.5-VL" in str(path):
        assert model.model_name_or_path == f"Qwen/{path.parts[-3]}" and model.use_peft
        if stage == "grpo":
            assert training.curriculum == path.stem.removeprefix("config_").removesuffix("_ours")
            released = not path.stem.endswith("_ours")  # the released setup; _ours: our choices
            assert (script.lora_scope == "all_linear_but_vision") == released
            # the released trainer's plain k3 KL and its GenerationConfig's top_k 50; TRL's defaults otherwise
            assert training.use_bias_correction_kl == (not released) and training.top_k == (50 if released else 0)
            assert (script.citynav_reward == "released") == released
            assert script.view_altitude_m == (50 if released else None)  # NavGym's fix_altitude in released images
            assert script.eval_max_new_tokens in ((None,) if released else (None, 512))  # the protocol's budget
            assert (training.lr_scheduler_type == "linear") == released and (script.prompt == "released") == released
            assert (script.eval_protocol == "flightgpt") == released and (training.loss_type == "grpo") == released
            if training.curriculum != "uniform":
                assert training.curriculum_difficulty_scale == ("raw" if released else "rank")
                assert (script.sade_protocol == "released") == released
                assert script.difficulty_model == ("Qwen/Qwen2.5-VL-7B-Instruct" if released else None)
                assert script.difficulty_dtype == ("float16" if released else None)  # the released SA-DE script
            assert (training.learning_rate, training.num_generations) == (1e-5, 4)
            # the released order: one epoch over the offline list (TRL shuffles it); ours: 2,000 drawn steps
            assert training.curriculum_order == ("released" if released else "step")
            if released:
                assert training.max_steps == -1 and training.num_train_epochs == 1
                assert training.curriculum_list_steps == (2000 if training.curriculum == "gaussian" else None)
            else:
                assert training.max_steps == 2000
            assert training.curriculum_sigma == 0.3 and training.curriculum_mu0 == 0.0 and training.beta == 0.04
        else:
            released = not path.stem.endswith("_ours")  # FlightGPT's LLaMA-Factory SFT; _ours: the paper's lr
            assert training.learning_rate == (5e-5 if released else 2e-5) and training.num_train_epochs == 2
            assert model.lora_dropout == (0.0 if released else 0.05) and (script.prompt == "released") == released
            assert script.max_pixels == (16032016 if released else 1003520)
            assert script.view_altitude_m == (50 if released else None)
            assert script.sft_answers == ("released" if released else "templated")  # FlightGPT's demonstrations
            assert script.lora_scope == "language_model_linear" and script.merge_adapter
            assert script.sft_loss == "response"
            assert training.per_device_train_batch_size * training.gradient_accumulation_steps * 2 == 16


def test_trl_curriculum_grpo_runs_two_steps_on_a_local_dataset(tmp_path, capsys):
    tokenizer = text_tokenizer()
    model_dir = tmp_path / "model"
    build_causal_lm(tokenizer).save_pretrained(model_dir)
    tokenizer.save_pretrained(model_dir)
    rows = [{"prompt": f"item {i} :", "answer": str(i % 10), "difficulty": (i % 7) / 7} for i in range(24)]
    data = tmp_path / "data.jsonl"
    data.write_text("\n".join(json.dumps(r) for r in rows))
    status = trl_curriculum_main(
        [
            "grpo",
            "--model_name_or_path",
            str(model_dir),
            "--dataset_name",
            str(data),
            "--reward_funcs",
            "trl_curriculum.arithmetic.answer_match_reward",
            "--curriculum",
            "gaussian",
            "--output_dir",
            str(tmp_path / "out"),
            "--max_steps",
            "2",
            "--per_device_train_batch_size",
            "4",
            "--num_generations",
            "2",
            "--max_completion_length",
            "4",
            "--use_cpu",
            "true",
            "--report_to",
            "none",
            "--save_strategy",
            "no",
            "--logging_steps",
            "1",
        ]
    )
    assert "Trained 2 steps with curriculum='gaussian'" in capsys.readouterr().out
    assert (tmp_path / "out" / "model.safetensors").exists()
    assert status is None  # the console script runs sys.exit(main()): anything else is printed and exits 1


def test_trl_curriculum_grpo_refuses_an_unknown_config_key(tmp_path, capsys):
    data = tmp_path / "data.jsonl"
    data.write_text("\n".join(json.dumps({"prompt": f"{i} +", "difficulty": i / 8}) for i in range(8)))
    config = tmp_path / "config.yaml"
    config.write_text("curriculm: gaussian\n")  # misspelled: it would train with curriculum='none'
    with pytest.raises(SystemExit):
        trl_curriculum_main(
            ["grpo", "--config", str(config), "--model_name_or_path", "m", "--dataset_name", str(data)]
            + ["--reward_funcs", "trl_curriculum.arithmetic.answer_match_reward", "--output_dir", str(tmp_path)]
            + ["--use_cpu", "true"]
        )
    assert "Unknown arguments from config file: ['--curriculm', 'gaussian']" in capsys.readouterr().err


@pytest.mark.parametrize(
    "config_text, model, message",
    [
        ("curriculum: gaussian\n  bad: [\n", "m", "config.yaml is not valid YAML"),
        (
            "curriculum_reward_range: 3\n",
            "m",
            r"curriculum_reward_range must be \[low, high\] \(a list of two numbers\), got 3",
        ),
        (
            "curriculum_update_delay_steps: 1.5\n",
            "m",
            "curriculum_update_delay_steps must be an integer >= 1 .*got 1.5",
        ),
        (
            "curriculum_update_delay_steps: true\n",
            "m",
            "curriculum_update_delay_steps must be an integer >= 1 .*got True",
        ),
        ("curriculum: gaussian\n", "./no/such/model", "--model_name_or_path ./no/such/model does not exist"),
    ],
)
def test_trl_curriculum_grpo_names_a_bad_config_or_model_without_a_traceback(
    tmp_path, capsys, config_text, model, message
):
    data = tmp_path / "data.jsonl"
    data.write_text("\n".join(json.dumps({"prompt": f"{i} +", "difficulty": i / 8}) for i in range(8)))
    config = tmp_path / "config.yaml"
    config.write_text(config_text)
    with pytest.raises(SystemExit):
        trl_curriculum_main(
            ["grpo", "--config", str(config), "--model_name_or_path", model, "--dataset_name", str(data)]
            + ["--reward_funcs", "trl_curriculum.arithmetic.answer_match_reward", "--output_dir", str(tmp_path)]
            + ["--use_cpu", "true"]
        )
    error = capsys.readouterr().err
    assert re.search(message, error) and "Traceback" not in error


def test_a_recipes_refusal_is_one_line_not_a_traceback(tmp_path):
    result = subprocess.run(
        [sys.executable, str(RECIPES / "eval_citynav.py"), "--policy", "oracle", "--output_dir", str(tmp_path)]
        + ["--synth_episodes", "2", "--limit", "1", "--splits", "no_such_split"],
        capture_output=True,
        text=True,
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "eval_citynav.py: No episodes for split(s) ['no_such_split']" in result.stderr


def test_trl_curriculum_grpo_names_a_bad_reward(tmp_path, capsys):
    with pytest.raises(SystemExit):
        trl_curriculum_main(
            [
                "grpo",
                "--model_name_or_path",
                "x",
                "--dataset_name",
                "y",
                "--reward_funcs",
                "no_such_reward",
                "--output_dir",
                str(tmp_path),
                "--use_cpu",
                "true",
            ]
        )
    assert "Unknown reward function 'no_such_reward'" in capsys.readouterr().err


def test_trl_curriculum_grpo_accepts_every_reward_trl_grpo_names():
    import dataclasses

    from trl.scripts.grpo import GRPOScriptArguments

    from trl_curriculum.grpo_script import reward_function, trl_reward_registry

    help_text = next(f for f in dataclasses.fields(GRPOScriptArguments) if f.name == "reward_funcs").metadata["help"]
    registry = trl_reward_registry()
    assert {"accuracy_reward", "think_format_reward", "get_soft_overlong_punishment"} <= registry.keys()
    assert all(f"`{name}`" in help_text for name in registry)
    overlong = reward_function("get_soft_overlong_punishment")  # built with TRL's script's values
    assert overlong(completion_ids=[[0] * 100, [0] * 1280]) == [0.0, pytest.approx(-1.0)]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--dataset_name", "d.jsonl", "--reward_funcs", "accuracy_reward"], "Give --model_name_or_path"),
        (["--model_name_or_path", "m", "--reward_funcs", "accuracy_reward"], "Give --dataset_name"),
    ],
)
def test_trl_curriculum_grpo_asks_for_a_model_and_data_first(tmp_path, capsys, argv, message):
    # bf16 is TRL's default and this machine has no GPU: that error must not be the first thing a user sees
    with pytest.raises(SystemExit):
        trl_curriculum_main(["grpo", *argv, "--output_dir", str(tmp_path)])
    assert message in capsys.readouterr().err


def test_sft_adapter_and_merged_model_both_start_grpo(tmp_path):
    sft = tmp_path / "sft"
    out = run(
        [
            sys.executable,
            str(RECIPES / "sft_citynav.py"),
            "--output_dir",
            str(sft),
            "--max_steps",
            "2",
            "--use_peft",
            "true",
            "--lora_r",
            "4",
            "--lora_alpha",
            "8",
            "--lora_scope",
            "language_model_linear",
            "--merge_adapter",
            "true",
            "--synth_episodes",
            "12",
        ]
    )
    assert "Merged the adapter into its base" in out
    adapter = json.loads((sft / "adapter_config.json").read_text())
    assert "language_model" in adapter["target_modules"] and "gate_proj" in adapter["target_modules"]
    from safetensors import safe_open

    with safe_open(str(sft / "adapter_model.safetensors"), "pt") as weights:
        names = list(weights.keys())
    assert any(".mlp.gate_proj.lora_A" in n for n in names)  # the LM's MLP is trained, as FlightGPT does
    assert not any("visual" in n for n in names)  # the vision tower stays frozen
    assert not any("lm_head" in n for n in names)  # LLaMA-Factory's `lora_target: all` leaves lm_head out
    # the tiny SFT config trains at 224 x 224 and the merged model says so
    assert json.loads((sft / "merged" / "citynav_run.json").read_text())["max_pixels"] == 224 * 224
    grpo = [
        sys.executable,
        str(RECIPES / "grpo_citynav.py"),
        "--max_steps",
        "1",
        "--per_device_train_batch_size",
        "2",
        "--num_generations",
        "2",
        "--max_completion_length",
        "8",
        "--use_cpu",
        "true",
        "--bf16",
        "false",
        "--report_to",
        "none",
        "--save_strategy",
        "no",
        "--eval_splits",
        "[]",
        "--max_pixels",
        "50176",
        "--synth_episodes",
        "12",
        "--learning_rate",
        "1e-4",
    ]
    out = run(grpo + ["--model_name_or_path", str(sft), "--output_dir", str(tmp_path / "from-adapter")])
    assert "Loaded the LoRA adapter" in out and (tmp_path / "from-adapter" / "model.safetensors").exists()
    run(grpo + ["--model_name_or_path", str(sft / "merged"), "--output_dir", str(tmp_path / "from-merged")])
    assert (tmp_path / "from-merged" / "model.safetensors").exists()


def test_paper_table_dry_run_lists_every_row_at_its_training_resolution(capsys):
    import paper_table

    paper_table.main(["--dry-run", "--citynav_root", "/data/citynav"])
    out = capsys.readouterr().out
    lines = out.splitlines()
    grpo = [line for line in lines if "grpo_citynav.py" in line]
    folders = {line.split("--output_dir ")[1].split()[0] for line in grpo}
    assert len(grpo) == 9 and len(folders) == 9 and all("/released/" in f for f in folders)
    # the released order: Random and Naive CL run one epoch over the pool, whose steps are known once they train
    assert "# 9 rows trained; 9 GRPO, 21 sweep, 13 evaluate; 44 commands; 6 row(s)' sweeps planned once" in out
    assert "/data/citynav/cleaned_final.json is missing" in out  # the SFT stage would stop there
    assert sum("sft/config_citynav.yaml" in line for line in lines) == 1
    sft_line = next(line for line in lines if "sft_citynav.py" in line)
    assert sft_line.startswith("accelerate launch --config_file recipes/accelerate_configs/zero3.yaml")  # FlightGPT's
    assert all("config_" in line and "_ours" not in line for line in grpo)  # the released setup by default
    assert sum("--model_name_or_path outputs/paper_table/released/sft-7B/merged" in line for line in grpo) == 3
    evaluations = [line for line in lines if "eval_citynav.py" in line]
    assert len(evaluations) == 21 + 13
    assert all("--protocol flightgpt" in line and "--overwrite" not in line for line in evaluations)
    # every model evaluated at the resolution it trains at (the released configs': 16,032,016 px)
    assert all("--max_pixels 16032016" in line for line in evaluations if "--policy random" not in line)
    assert all("eval-flightgpt" in line or "sweep-flightgpt" in line for line in evaluations)
    assert out.count("checkpoint-250 ") == 3  # the SR-vs-step sweep, every 250 steps on Test-Unseen
    assert any("--policy random" in line for line in evaluations)  # the paper's Random row
    base = [line for line in evaluations if "Qwen2.5-VL-7B-Instruct-base/eval" in line]
    assert base and "--model_name_or_path Qwen/Qwen2.5-VL-7B-Instruct" in base[0] and "--prompt released" in base[0]
    paper_table.main(["--dry_run", "--citynav_root", "/data/citynav", "--setup", "ours"])
    ours = capsys.readouterr().out
    assert "# 9 rows trained; 9 GRPO, 63 sweep, 13 evaluate; 86 commands" in ours  # 2,000 steps for every row
    assert "/ours/" in ours and "--protocol strict" in ours and "--max_pixels 1003520" in ours
    assert "config_citynav_ours.yaml" in ours and "--prompt released" not in ours
    assert "zero2.yaml" in next(line for line in ours.splitlines() if "sft_citynav.py" in line)


def test_paper_table_plans_an_epoch_rows_sweep_from_the_steps_its_run_has(tmp_path, capsys):
    import paper_table

    argv = ["--dry_run", "--citynav_root", "/data/citynav", "--out", str(tmp_path), "--rows"]
    paper_table.main([*argv, "Qwen2.5-VL-7B-Instruct-base-uniform"])
    assert "planned once it has trained" in capsys.readouterr().out
    checkpoint = tmp_path / "released" / "Qwen2.5-VL-7B-Instruct-base-uniform" / "checkpoint-250"
    checkpoint.mkdir(parents=True)
    (checkpoint / "trainer_state.json").write_text(json.dumps({"max_steps": 800, "global_step": 250}))
    paper_table.main([*argv, "Qwen2.5-VL-7B-Instruct-base-uniform"])
    out = capsys.readouterr().out
    assert "1 GRPO, 3 sweep, 1 evaluate" in out and "planned once" not in out  # steps 250, 500, 750 of 800
    assert "step 750" in out and "step 1000" not in out


def test_paper_table_tiny_plan_follows_the_run_it_sweeps(capsys):
    import paper_table

    paper_table.main(["--tiny", "--dry-run"])  # the tiny config trains 30 steps: no checkpoint at 250
    assert "0 sweep" in capsys.readouterr().out
    paper_table.main(["--tiny", "--dry-run", "--eval-every", "10"])
    out = capsys.readouterr().out
    assert "9 GRPO, 18 sweep, 13 evaluate" in out and "strict protocol" in out
    paper_table.main(["--tiny", "--dry-run", "--rows", "random-actions", "Qwen2.5-VL-3B-Instruct-base-naive"])
    out = capsys.readouterr().out
    assert "1 GRPO, 0 sweep, 2 evaluate" in out and "SFT warm start" not in out  # no row starts from the SFT
    with pytest.raises(SystemExit):
        paper_table.main(["--tiny", "--dry-run", "--rows", "qwen-7b"])
    assert "invalid choice: 'qwen-7b'" in capsys.readouterr().err


def test_paper_table_runs_end_to_end_on_the_tiny_model_and_resumes(tmp_path):
    # one row of each kind (the random baseline, a model without RL, SFT + GRPO with its sweep): the full plan is
    # the dry runs' above, and every row runs the same commands as one of these
    measured = ["random-actions", "Qwen2.5-VL-7B-Instruct-base", "Qwen2.5-VL-7B-Instruct-sft-gaussian"]
    command = [sys.executable, str(RECIPES / "paper_table.py"), "--tiny", "--max_steps", "2", "--eval_every", "1"]
    command += ["--out", str(tmp_path), "--rows", *measured]
    run(command, timeout=1800)
    table = (tmp_path / "released" / "table-strict.md").read_text()
    cells = {}
    for line in table.splitlines():
        name = line.split(" | ")[0].removeprefix("| ")
        if name in paper_table_row_names():
            cells[paper_table_rows()[paper_table_row_names().index(name)]] = line
    assert len(cells) == 13  # every row of the paper's table is listed, measured or not
    for folder, line in cells.items():
        if folder in measured:  # every cell: published / measured
            assert " / -" not in line
            assert (tmp_path / "released" / folder / "eval-strict" / "summary_val_seen.json").exists()
        else:
            assert line.count(" / -") == 12 and not (tmp_path / "released" / folder).exists()
    assert "| Qwen2.5-VL-7B-SFT + RL (SA-GCS) | 59.68 / " in table and "| GPT-4o | 155.80 / - |" in table
    sweep = tmp_path / "released" / measured[-1] / "sweep-strict" / "step-1" / "summary_test_unseen.json"
    assert sweep.exists()
    assert (tmp_path / "released" / "sr_vs_step-strict.png").stat().st_size > 5000
    again = run(command, timeout=600)  # everything is there: every step skipped, nothing replaced
    assert again.count("(done: skipped)") == again.count("\n# ") - 1 == 7


def paper_table_rows():
    import paper_table

    return [row.folder for row in paper_table.ROWS]


def paper_table_row_names():
    import paper_table

    return [row.name for row in paper_table.ROWS]


def test_response_only_sft_puts_the_loss_on_the_answer(city_root, vlm_cache, tmp_path):
    from trl import SFTTrainer

    from citynav.build import build_dataset
    from citynav.data import CityNav

    model, processor, _ = tiny_vlm(vlm_cache)
    datasets = {
        task: build_dataset(CityNav(city_root), "val_seen", task=task, max_pixels=112 * 112, limit=2)
        for task in ("sft", "sft_completion")
    }
    assert datasets["sft_completion"].column_names == ["prompt", "completion", "images", "episode_id"]
    labelled = {}
    for task, dataset in datasets.items():
        config = SFTConfig(
            output_dir=str(tmp_path / task), use_cpu=True, bf16=False, report_to="none", max_length=None
        )
        trainer = SFTTrainer(model=model, args=config, train_dataset=dataset, processing_class=processor)
        batch = trainer.data_collator([dict(dataset[0])])
        labelled[task] = int((batch["labels"] != -100).sum())
        total = int(batch["attention_mask"].sum())
    answer = len(processor.tokenizer(datasets["sft_completion"][0]["completion"][0]["content"])["input_ids"])
    assert labelled["sft"] > 3 * labelled["sft_completion"]  # the whole conversation vs the answer
    assert answer <= labelled["sft_completion"] <= answer + 3 and labelled["sft_completion"] < total / 3


def test_grpo_recipe_checks_its_evaluation_names_before_training():
    import grpo_citynav

    # a misspelt name used to end the run after training, its report unwritten
    with pytest.raises(ValueError, match=r"eval_baselines: unknown name\(s\) \['randm'\]; known: oracle, landmark"):
        grpo_citynav.GRPOCityNavArguments(eval_baselines=["random", "randm"])
    with pytest.raises(ValueError, match=r"eval_splits: unknown name\(s\) \['val_sen'\]"):
        grpo_citynav.GRPOCityNavArguments(eval_splits=["val_sen"])
    quiet = grpo_citynav.GRPOCityNavArguments(eval_splits=["none"], eval_baselines=["[]"])  # a command line's empty
    assert quiet.eval_splits == [] and quiet.eval_baselines == []
