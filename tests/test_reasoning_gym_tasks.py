"""reasoning-gym tasks as TRL datasets: levels mapped onto one difficulty axis, deterministic splits with the
held-out set apart, the verifiers as rewards on fuzzed completions, a few GRPO steps under every curriculum, and the
recipe and the command-line hand-off."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from factory import grpo_trainer

pytest.importorskip("reasoning_gym")

from trl_curriculum.cli import main as cli_main  # noqa: E402
from trl_curriculum.reasoning_gym_tasks import (  # noqa: E402
    TaskLevels,
    build_splits,
    read_answer,
    reasoning_gym_reward,
    scores_by_level,
)

ROOT = Path(__file__).parent.parent


@pytest.mark.parametrize(
    "spec, message",
    [
        ("chain_sum", "expected 'task:attribute=first-last"),
        ("chain_sum:num_digits=2", "is not 'attribute=first-last'"),
        ("no_such_task:n=0-1", "reasoning-gym has no task 'no_such_task'"),
        ("chain_sum:digits=0-1", r"no curriculum attribute 'digits'; it has \['num_digits', 'num_terms'\]"),
        ("chain_sum:num_digits=3-1", "levels 3-1 run backwards; write 1-3"),
        ("chain_sum:num_digits=0-1,num_digits=2-3", "attribute 'num_digits' is given twice"),
        ("chain_sum:num_digits=0-40", "levels 0-40 outside 0-9"),
        # reasoning-gym's upper bound makes gcd's top value level the one below it: one problem set, two labels
        ("gcd:value=2-3", "task levels 0 and 1 make the same problems"),
    ],
)
def test_a_bad_task_spec_is_refused_naming_what_is_wrong(spec, message):
    with pytest.raises(ValueError, match=message):
        TaskLevels.parse(spec)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"tasks": []}, "needs at least one task"),
        ({"tasks": ["chain_sum:num_digits=0-1"]}, "tasks must be TaskLevels"),
        ({"tasks": [TaskLevels("chain_sum", (("num_digits", 3, 0),))]}, "levels 3-0 run backwards"),  # built by hand
        ({"tasks": [TaskLevels("chain_sum", ())]}, "no attribute moves"),
        ({"per_level": 2.5}, "per_level must be an integer >= 1, got 2.5"),
        ({"per_level": True}, "per_level must be an integer >= 1, got True"),
        ({"held_out_per_level": "2"}, "held_out_per_level must be an integer >= 0, got '2'"),
        ({"seed": 1.5}, "seed must be an integer, got 1.5"),
    ],
)
def test_build_splits_refuses_bad_arguments_naming_them(change, message):
    arguments = {"tasks": [TaskLevels.parse("chain_sum:num_digits=0-1")], "per_level": 2, "held_out_per_level": 1}
    with pytest.raises((TypeError, ValueError), match=message):
        build_splits(**{**arguments, **change})


def test_a_numpy_seed_is_the_same_seed():
    tasks = [TaskLevels.parse("chain_sum:num_digits=0-0")]
    assert _rows(build_splits(tasks, 2, 1, seed=np.int64(3))[0]) == _rows(build_splits(tasks, 2, 1, seed=3)[0])


def _rows(dataset):
    return [{k: dataset[i][k] for k in dataset.column_names} for i in range(len(dataset))]


def test_levels_become_one_axis_and_the_splits_are_deterministic_and_apart():
    tasks = [TaskLevels.parse("chain_sum:num_digits=0-3"), TaskLevels.parse("products:num_digits=0-1")]
    pool, held = build_splits(tasks, per_level=6, held_out_per_level=3, seed=5)
    assert len(pool) == 6 * (4 + 2) and len(held) == 3 * (4 + 2)
    assert {"prompt", "answer", "task", "level", "difficulty", "metadata"} <= set(pool.column_names)
    by_task = {
        t: sorted({(lv, d) for tk, lv, d in zip(pool["task"], pool["level"], pool["difficulty"]) if tk == t})
        for t in ("chain_sum", "products")
    }
    assert by_task["chain_sum"] == [(0, 0.0), (1, 1 / 3), (2, 2 / 3), (3, 1.0)]
    assert by_task["products"] == [(0, 0.0), (1, 1.0)]  # each task spans [0, 1] by its own levels
    digits = [json.loads(m)["num_digits"] for m, t in zip(pool["metadata"], pool["task"]) if t == "chain_sum"]
    levels = [lv for lv, t in zip(pool["level"], pool["task"]) if t == "chain_sum"]
    assert all(d == lv + 1 for d, lv in zip(digits, levels))  # a level's own value, not a range up to it
    again, held_again = build_splits(tasks, per_level=6, held_out_per_level=3, seed=5)
    assert _rows(again) == _rows(pool) and _rows(held_again) == _rows(held)
    other, _ = build_splits(tasks, per_level=6, held_out_per_level=3, seed=6)
    assert _rows(other) != _rows(pool)
    questions = {p[0]["content"] for p in pool["prompt"]}
    assert not questions & {p[0]["content"] for p in held["prompt"]}  # no held-out question in the pool
    assert len(questions) == len(pool)  # nor twice in it


def test_a_number_is_its_last_one_signed_by_either_minus():
    assert read_answer("7 - 19 = \u221212, so \u221212", "number") == "-12"
    assert read_answer("1,234 then -5.5", "number") == "-5.5" and read_answer("none here", "number") is None
    assert read_answer("so: -3", "number") == "-3" == read_answer("(-3)", "number")


@pytest.mark.parametrize("text", ["step 5-3", "x-3", "1e-3", "(2)-3"])
def test_a_minus_between_terms_is_no_sign(text):
    """An oracle of -3 does not take credit from a completion ending in a subtraction's last term."""
    assert read_answer(text, "number") == "3"
    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-0")], per_level=40, held_out_per_level=0)
    negative = pool.filter(lambda row: row["answer"].startswith("-")).select(range(1))
    columns = {k: negative[k] for k in negative.column_names if k != "prompt"}
    term = negative["answer"][0].lstrip("-")
    assert reasoning_gym_reward([text.replace("3", term)], **columns) == [0.0]
    assert reasoning_gym_reward([f"= -{term}"], **columns) == [1.0]


def test_a_tag_answer_is_the_last_closed_block_up_to_its_own_closing_tag():
    assert read_answer("<answer>-3</answer> and a stray </answer>", "tag") == "-3"
    assert read_answer("<answer>1</answer> <answer>2</answer>", "tag") == "2"
    assert read_answer("<answer>1</answer> then <answer>unclosed", "tag") == "1"
    assert read_answer("<answer>unclosed", "tag") is read_answer("<answer> </answer>", "tag") is None


def test_a_line_answer_drops_each_line_s_trailing_spaces():
    assert read_answer("Rotated:\n1 2  \n3 4\t\n\n", "line", lines=2) == "1 2\n3 4"


def test_the_verifier_scores_what_the_completion_answers():
    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-1")], per_level=4, held_out_per_level=0)
    columns = {k: pool[k] for k in pool.column_names if k != "prompt"}
    right = [f"Let me add. The result is {a}." for a in pool["answer"]]
    wrong = [f"{int(a) + 1}" for a in pool["answer"]]
    assert reasoning_gym_reward(right, **columns) == [1.0] * len(pool)
    assert reasoning_gym_reward(wrong, **columns) == [0.0] * len(pool)
    chat = [[{"role": "assistant", "content": a}] for a in pool["answer"]]  # conversational completions
    assert reasoning_gym_reward(chat, **columns) == [1.0] * len(pool)
    tagged, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-0")], 2, 0, answer_format="tag")
    assert "<answer></answer>" in tagged["prompt"][0][0]["content"]
    cols = {k: tagged[k] for k in tagged.column_names if k != "prompt"}
    answers = [f"<think>{int(a) + 5}</think><answer> {a} </answer>" for a in tagged["answer"]]
    assert reasoning_gym_reward(answers, **cols) == [1.0, 1.0]


def test_held_out_scores_keep_partial_credit_apart_from_exact_answers():
    """chain_sum gives partial credit to an answer holding the oracle's digits (12 for 120 scores 2/3): the mean
    score counts it, the exact share does not."""
    _, held = build_splits([TaskLevels.parse("chain_sum:num_digits=0-1")], per_level=1, held_out_per_level=4, seed=3)
    levels = np.asarray(held["level"])
    texts = [a if lv == 0 else a + "0" for a, lv in zip(held["answer"], levels)]  # level 1: the oracle, one digit on
    partial = reasoning_gym_reward(texts, **{k: held[k] for k in held.column_names if k != "prompt"})
    scores = scores_by_level(texts, held)
    assert scores["chain_sum level 0"] == scores["chain_sum level 0 exact"] == 1.0
    assert scores["chain_sum level 1 exact"] == 0.0 and 0.0 < scores["chain_sum level 1"] < 1.0
    assert scores["chain_sum level 1"] == pytest.approx(np.mean([r for r, lv in zip(partial, levels) if lv == 1]))
    assert scores["all exact"] == 0.5 and scores["all"] == pytest.approx(np.mean(partial))


@pytest.mark.parametrize(
    "text",
    [
        "",
        None,
        7,
        "<answer>",
        "</answer><answer>",
        "<answer>" * 10_000,
        "9" * 200_000,
        "1,2,3," * 50_000,
        "\n" * 10**5,
        "\x00\ud800 é 🎉",
        "-" * 10**5 + "5",
        "<answer>" + "x" * 10**6 + "</answer>",
    ],
)
def test_model_output_is_data_read_in_linear_time_and_never_raising(text):
    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-0")], per_level=1, held_out_per_level=0)
    columns = {k: pool[k] for k in pool.column_names if k != "prompt"}
    start = time.perf_counter()
    for kind in ("tag", "number", "line"):
        read_answer(text, kind)
    rewards = reasoning_gym_reward([text], **columns)
    assert rewards[0] in (0.0, 1.0) and time.perf_counter() - start < 5.0


@pytest.mark.parametrize("curriculum", ["uniform", "gaussian", "adaptive", "learnability", "thompson", "levelup"])
def test_a_few_grpo_steps_under_every_curriculum(tmp_path, curriculum):
    from datasets import Dataset

    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-2")], per_level=8, held_out_per_level=0)
    plain = Dataset.from_dict(
        {**{k: pool[k] for k in pool.column_names}, "prompt": [p[0]["content"] for p in pool["prompt"]]}
    )
    trainer = grpo_trainer(
        tmp_path,
        dataset=plain,
        reward_funcs=reasoning_gym_reward,
        curriculum=curriculum,
        max_steps=2,
        curriculum_task_column="task" if curriculum == "levelup" else None,
    )
    trainer.train()
    assert trainer.state.global_step == 2
    rewards = [
        h["rewards/reasoning_gym_reward/mean"]
        for h in trainer.state.log_history
        if "rewards/reasoning_gym_reward/mean" in h
    ]
    assert rewards and all(0.0 <= r <= 1.0 for r in rewards)


def test_the_recipe_and_the_command_line_hand_off(tmp_path, capsys):
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    recipe = subprocess.run(
        [
            sys.executable,
            str(ROOT / "recipes" / "grpo_reasoning_gym.py"),
            "--max_steps",
            "2",
            "--output_dir",
            str(tmp_path / "recipe"),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert recipe.returncode == 0, recipe.stderr[-3000:]
    assert "Trained 2 steps on 32 problems (chain_sum:num_digits=0-1)" in recipe.stdout
    assert "chain_sum level 1:" in recipe.stdout
    cli_main(
        [
            "reasoning-gym",
            "--tasks",
            "chain_sum:num_digits=0-1",
            "--out",
            str(tmp_path / "gym"),
            "--per_level",
            "4",
            "--held_out_per_level",
            "2",
        ]
    )
    assert "Wrote 8 training and 4 held-out problems" in capsys.readouterr().out
    made_with = json.loads((tmp_path / "gym" / "tasks.json").read_text())
    assert made_with["per_level"] == 4 and made_with["held_out_per_level"] == 2 and made_with["answer_format"]
    from datasets import load_dataset

    loaded = load_dataset(str(tmp_path / "gym" / "data"))
    assert set(loaded) == {"train", "test"} and len(loaded["train"]) == 8
    assert np.allclose(sorted(set(loaded["train"]["difficulty"])), [0.0, 1.0])
    again = ["reasoning-gym", "--tasks", "chain_sum:num_digits=0-2", "--out", str(tmp_path / "gym")]
    with pytest.raises(SystemExit):  # an earlier dataset is not replaced without --overwrite
        cli_main(again)
    assert "already holds a dataset" in capsys.readouterr().err
    cli_main([*again, "--per_level", "2", "--held_out_per_level", "1", "--overwrite"])
    assert "Wrote 6 training" in capsys.readouterr().out
    cli_main([*again, "--per_level", "2", "--held_out_per_level", "0", "--overwrite"])  # no held-out split
    assert "Wrote 6 training and 0 held-out problems" in capsys.readouterr().out
    assert set(load_dataset(str(tmp_path / "gym" / "data"))) == {"train"}  # the earlier job's test split is gone


@pytest.mark.parametrize("tasks", ["tasks: chain_sum:num_digits=0-1", "tasks: []"])
def test_the_recipe_refuses_tasks_that_are_not_a_list_of_specs_before_any_model(tmp_path, tasks):
    """A YAML string would be read spec by character ('c', 'h', ...), an empty list would train on nothing."""
    config = tmp_path / "config.yaml"
    config.write_text(f"{tasks}\noutput_dir: {tmp_path / 'out'}\nuse_cpu: true\nbf16: false\n")
    run = subprocess.run(
        [sys.executable, str(ROOT / "recipes" / "grpo_reasoning_gym.py"), "--config", str(config)],
        cwd=ROOT,
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode != 0 and "tasks must be a list of one or more task specs" in run.stderr
    assert "building a tiny random model" not in run.stdout


@pytest.mark.parametrize("out", ["afile", "afile/below"])
def test_the_command_refuses_an_out_blocked_by_a_file_before_building(tmp_path, capsys, out):
    (tmp_path / "afile").write_text("not a folder")
    with pytest.raises(SystemExit):
        cli_main(["reasoning-gym", "--tasks", "chain_sum:num_digits=0-0", "--out", str(tmp_path / out)])
    error = capsys.readouterr().err
    assert f"{tmp_path / 'afile'} is a file, not a folder" in error and "Traceback" not in error


def test_a_task_named_twice_is_refused_not_merged():
    specs = [TaskLevels.parse("chain_sum:num_digits=0-1"), TaskLevels.parse("chain_sum:num_terms=0-1")]
    with pytest.raises(ValueError, match=r"Task\(s\) \['chain_sum'\] named more than once"):
        build_splits(specs, 2, 1)


@pytest.mark.parametrize("spec", ["mini_sudoku:empty=0-0", "futoshiki:board_size=0-0", "rotate_matrix:n=0-0"])
def test_an_answer_spanning_lines_is_read_whole(spec):
    """A grid's answer is its rows: the completion's last lines, as many as the oracle's (blank ones included)."""
    pool, _ = build_splits([TaskLevels.parse(spec)], per_level=2, held_out_per_level=0)
    assert all("\n" in a for a in pool["answer"]) and set(pool["answer_kind"]) == {"line"}
    columns = {k: pool[k] for k in pool.column_names if k != "prompt"}
    worked = [f"Let me think.\nThe grid is:\n\n{a}\n\n" for a in pool["answer"]]
    assert reasoning_gym_reward(worked, **columns) == [1.0, 1.0]
    first_row_only = [a.splitlines()[0] for a in pool["answer"]]
    assert max(reasoning_gym_reward(first_row_only, **columns)) < 1.0


@pytest.mark.parametrize(
    "spec, message",
    [
        ("time_intervals:max_time_difference_seconds=0-0", "values JSON cannot store"),  # dates
        ("word_sorting:num_words=0-0", "could not make task 'word_sorting'"),  # an enum read back as a string
    ],
)
def test_a_task_whose_settings_cannot_be_stored_is_refused_naming_it(spec, message):
    with pytest.raises(ValueError, match=message):
        build_splits([TaskLevels.parse(spec)], 1, 1)


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"task": ["chain_sum"]}, "column 'task' has 1 values for 4 completions"),
        ({"task": "chain_sum"}, "column 'task' must hold one value per completion"),
        ({"source_index": [10**6] * 4}, "column 'source_index', row 0: expected an index below"),
        ({"answer_kind": ["line", "bogus", "line", "line"]}, "column 'answer_kind', row 1"),
        ({"source_seed": [None] * 4}, "column 'source_seed', row 0: expected an integer"),
        ({"source_config": ["{not json"] * 4}, "column 'source_config', row 0"),
        ({"task": None}, "columns .* \\['task'\\] missing"),
        ({"task": ["chain_sum", "no_such_task", "chain_sum", "chain_sum"]}, "column 'task', row 1: expected a reas"),
        ({"source_config": ['{"min_terms": 2, "bogus": 1}'] * 4}, "row 0's source columns: .*could not make"),
    ],
)
def test_a_malformed_source_column_is_refused_naming_column_and_row(bad, message):
    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-0")], per_level=4, held_out_per_level=0)
    columns = {k: pool[k] for k in pool.column_names if k != "prompt"}
    with pytest.raises(ValueError, match=message):
        reasoning_gym_reward(["1"] * 4, **{**columns, **bad})


def test_a_source_column_left_out_is_named_not_a_type_error():
    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-0")], per_level=2, held_out_per_level=0)
    columns = {k: pool[k] for k in pool.column_names if k not in ("prompt", "source_size")}
    with pytest.raises(ValueError, match="columns .* \\['source_size'\\] missing"):
        reasoning_gym_reward(["1"] * 2, **columns)


def test_source_columns_that_regenerate_another_prompt_s_problem_are_refused():
    """A valid but misaligned row (the columns shuffled apart from the prompts) would grade against another
    problem without a word: the prompt TRL passes is checked against the problem its columns regenerate."""
    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-1")], per_level=2, held_out_per_level=0)
    columns = {k: pool[k] for k in pool.column_names if k != "prompt"}
    assert reasoning_gym_reward(pool["answer"], prompts=pool["prompt"], **columns) == [1.0] * 4
    as_text = [p[0]["content"] for p in pool["prompt"]]  # a plain-text prompt is read as well
    assert reasoning_gym_reward(pool["answer"], prompts=as_text, **columns) == [1.0] * 4
    shuffled = pool["prompt"][1:] + pool["prompt"][:1]
    with pytest.raises(ValueError, match="row 0: its source columns regenerate a problem its prompt does not ask"):
        reasoning_gym_reward(pool["answer"], prompts=shuffled, **columns)
    with pytest.raises(ValueError, match="3 prompts for 4 completions"):
        reasoning_gym_reward(pool["answer"], prompts=pool["prompt"][:3], **columns)


def test_a_group_s_completions_regenerate_their_entry_once():
    from trl_curriculum.reasoning_gym_tasks import _entry

    pool, _ = build_splits([TaskLevels.parse("chain_sum:num_digits=0-0")], per_level=1, held_out_per_level=0)
    group = {k: list(pool[k]) * 8 for k in pool.column_names if k != "prompt"}
    _entry.cache_clear()
    assert reasoning_gym_reward([pool["answer"][0]] * 8, **group) == [1.0] * 8
    assert _entry.cache_info().misses == 1
