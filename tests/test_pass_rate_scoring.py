"""Pass-rate difficulty (``trl_curriculum.difficulty.pass_rate``): a column in [0, 1] from the tiny model's own
samples, a row's samples seeded by the row, a resume that continues only the same job, every bad reward or
progress line named, and the ``trl-curriculum score --method pass-rate`` command whose output TRL's scripts read."""

import json
import math

import pytest
from datasets import Dataset, load_dataset
from factory import text_tokenizer

from trl_curriculum.cli import main
from trl_curriculum.difficulty.pass_rate import PROGRESS_FILE, HFSampler, score_pass_rate
from trl_curriculum.offline import build_causal_lm
from trl_curriculum.scales import pass_rate_samples


def rows(n=10):
    return Dataset.from_dict({"prompt": [f"item {i} :" for i in range(n)], "row_id": list(range(n))})


def length_reward(completions, row_id, **kwargs):
    # solved when the completion is short; row 0 always solved, row 1 never: both ends of the scale
    return [1.0 if r == 0 else 0.0 if r == 1 else float(len(c) % 2) for c, r in zip(completions, row_id)]


@pytest.fixture(scope="module")
def sampler():
    tokenizer = text_tokenizer()
    return HFSampler(build_causal_lm(tokenizer, seed=0).eval(), tokenizer, max_new_tokens=6)


def test_difficulty_is_one_minus_the_mean_reward(sampler):
    scored = score_pass_rate(sampler, rows(), [length_reward], num_samples=4, batch_size=3, show_progress=False)
    values = scored["difficulty"]
    assert values[0] == 0.0 and values[1] == 1.0
    assert all(0.0 <= v <= 1.0 and v * 4 == int(v * 4) for v in values)  # quarters: 4 binary samples


class Interrupting:
    """``length_reward`` that raises KeyboardInterrupt at its ``interrupt_at``-th call (the same job either way)."""

    def __init__(self, interrupt_at=None):
        self.calls, self.interrupt_at = 0, interrupt_at

    def __call__(self, completions, **kwargs):
        self.calls += 1
        if self.calls == self.interrupt_at:
            raise KeyboardInterrupt
        return length_reward(completions, **kwargs)


def test_an_interrupted_scoring_resumes_where_it_stopped(sampler, tmp_path):
    settings = dict(num_samples=4, batch_size=3, show_progress=False)
    with pytest.raises(KeyboardInterrupt):
        score_pass_rate(sampler, rows(), [Interrupting(interrupt_at=3)], out_dir=tmp_path, **settings)
    kept = [json.loads(line) for line in (tmp_path / "pass_rate_progress.jsonl").read_text().splitlines()[1:]]
    assert [e["row"] for e in kept] == list(range(6))
    resumed_reward = Interrupting()
    resumed = score_pass_rate(sampler, rows(), [resumed_reward], out_dir=tmp_path, **settings)
    assert resumed_reward.calls == 2  # rows 6-9 only: two batches of 3
    whole = score_pass_rate(sampler, rows(), [Interrupting()], **settings)
    assert resumed["difficulty"] == whole["difficulty"]


def test_bad_inputs_are_named(sampler):
    with pytest.raises(ValueError, match="no 'question' column"):
        score_pass_rate(sampler, rows(), [length_reward], prompt_column="question")
    with pytest.raises(ValueError, match="Row 0: every reward function returned None"):
        score_pass_rate(sampler, rows(2), [lambda completions, **kw: [None] * len(completions)], num_samples=2)
    with pytest.raises(ValueError, match="reward_range must be"):
        score_pass_rate(sampler, rows(), [length_reward], reward_range=(1.0, 1.0))


def test_score_command_with_the_pass_rate_method(tmp_path, capsys):
    tokenizer = text_tokenizer()
    model_dir = tmp_path / "model"
    build_causal_lm(tokenizer).save_pretrained(model_dir)
    tokenizer.save_pretrained(model_dir)
    data = tmp_path / "data.jsonl"
    data.write_text("\n".join(json.dumps({"prompt": f"item {i} :", "row_id": i}) for i in range(6)))
    main(
        [
            "score",
            "--method",
            "pass-rate",
            "--model",
            str(model_dir),
            "--dataset",
            str(data),
            "--out",
            str(tmp_path / "out"),
            "--reward_funcs",
            "test_pass_rate_scoring.length_reward",
            "--num_samples",
            "2",
            "--max_new_tokens",
            "4",
        ]
    )
    assert "Scored 6 rows (pass-rate)" in capsys.readouterr().out
    assert load_dataset(str(tmp_path / "out" / "data"), split="train")["difficulty"]
    with pytest.raises(SystemExit):
        main(
            [
                "score",
                "--method",
                "pass-rate",
                "--model",
                str(model_dir),
                "--dataset",
                str(data),
                "--out",
                str(tmp_path / "o2"),
            ]
        )
    assert "needs --reward_funcs" in capsys.readouterr().err


def test_a_rows_scores_do_not_depend_on_the_batch_it_landed_in(sampler):
    one = score_pass_rate(sampler, rows(7), [length_reward], num_samples=4, batch_size=1, show_progress=False)
    four = score_pass_rate(sampler, rows(7), [length_reward], num_samples=4, batch_size=4, show_progress=False)
    assert one["difficulty"] == four["difficulty"]
    other_seed = score_pass_rate(sampler, rows(7), [length_reward], num_samples=4, seed=1, show_progress=False)
    assert other_seed["difficulty"] != one["difficulty"]  # the seed is what decides the samples
    assert pass_rate_samples(one, "difficulty") == 4  # tagged as a pass rate of 4 samples


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(dataset=rows(10).map(lambda r: {"prompt": r["prompt"] + "!"})), "dataset"),
        (dict(num_samples=2), "num_samples"),
        (dict(seed=3), "seed"),
        (dict(reward_weights=[2.0]), "reward_weights"),
    ],
)
def test_a_resume_of_another_job_is_refused_naming_the_difference(sampler, tmp_path, change, field):
    score_pass_rate(sampler, rows(10), [length_reward], num_samples=4, out_dir=tmp_path, show_progress=False)
    dataset = change.pop("dataset", rows(10))
    settings = {"num_samples": 4, **change}
    with pytest.raises(ValueError, match=f"another job.*{field}:"):
        score_pass_rate(sampler, dataset, [length_reward], out_dir=tmp_path, show_progress=False, **settings)


@pytest.mark.parametrize(
    "line, problem",
    [
        ('{"difficulty": 0.1}', "'row' must be a row index"),
        ("null", "expected an object"),
        ('{"row": 2, "difficulty": 7.5}', "'difficulty' must be a number in \\[0, 1\\]"),
        ('{"row": 2, "difficulty": -3}', "'difficulty' must be a number in \\[0, 1\\]"),
        ('{"row": 2, "difficulty": NaN}', "'difficulty' must be a number in \\[0, 1\\]"),
        ('{"row": 99, "difficulty": 0.5}', "'row' must be a row index in \\[0, 10\\)"),
        ("{not json", "not JSON"),
    ],
)
def test_a_damaged_progress_line_names_the_file_and_line(sampler, tmp_path, line, problem):
    score_pass_rate(sampler, rows(2), [length_reward], num_samples=2, out_dir=tmp_path, show_progress=False)
    path = tmp_path / PROGRESS_FILE
    header = path.read_text().splitlines()[0]
    job = json.loads(header)["job"]
    job["dataset"] = json.loads(header)["job"]["dataset"]
    # the same job over rows(10), with one damaged line after the header
    score_pass_rate(sampler, rows(10), [length_reward], num_samples=2, out_dir=tmp_path / "ten", show_progress=False)
    ten = tmp_path / "ten" / PROGRESS_FILE
    lines = ten.read_text().splitlines()
    ten.write_text("\n".join([lines[0], lines[1], line] + lines[2:]) + "\n")
    with pytest.raises(ValueError, match=f"{PROGRESS_FILE}, line 3: {problem}"):
        score_pass_rate(sampler, rows(10), [length_reward], num_samples=2, out_dir=tmp_path / "ten")


def test_a_torn_last_line_is_cut_off_and_scored_again(sampler, tmp_path):
    whole = score_pass_rate(sampler, rows(6), [length_reward], num_samples=2, out_dir=tmp_path, show_progress=False)
    path = tmp_path / PROGRESS_FILE
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:4]) + "\n" + lines[4][:7])  # rows 0-2 whole, row 3 torn mid-write
    resumed = score_pass_rate(sampler, rows(6), [length_reward], num_samples=2, out_dir=tmp_path, show_progress=False)
    assert resumed["difficulty"] == whole["difficulty"]
    entries = [json.loads(line) for line in path.read_text().splitlines()[1:]]  # every line parses: no glued append
    assert sorted(e["row"] for e in entries) == list(range(6))


@pytest.mark.parametrize(
    "returned, message",
    [
        (lambda n: [1.0], "returned 1 rewards for 8 completions"),
        (lambda n: [0.0] * (n - 1), "returned 7 rewards for 8 completions"),
        (lambda n: 1.0, "returned float 1.0"),
        (lambda n: ["yes"] * n, "returned 'yes' for completion 0"),
    ],
)
def test_a_reward_function_of_the_wrong_shape_is_named(sampler, returned, message):
    def misshapen(completions, **kwargs):
        return returned(len(completions))

    with pytest.raises(ValueError, match=f"Reward function .*misshapen {message}"):
        score_pass_rate(sampler, rows(2), [misshapen], num_samples=4, batch_size=2, show_progress=False)


def test_non_finite_rewards_count_as_unscored_and_bad_weights_are_refused(sampler):
    def infinite(completions, **kwargs):
        return [math.inf] * len(completions)

    with pytest.raises(ValueError, match="Row 0: every reward function returned None"):
        score_pass_rate(sampler, rows(2), [infinite], num_samples=2, show_progress=False)
    # beside a finite reward, inf is still "not scored", never a full success: the finite one decides
    mixed = score_pass_rate(sampler, rows(2), [infinite, length_reward], num_samples=2, show_progress=False)
    alone = score_pass_rate(sampler, rows(2), [length_reward], num_samples=2, show_progress=False)
    assert mixed["difficulty"] == alone["difficulty"]
    for weight in (math.nan, math.inf):
        with pytest.raises(ValueError, match="reward_weights must be finite"):
            score_pass_rate(sampler, rows(2), [length_reward], reward_weights=[weight], show_progress=False)
    with pytest.raises(ValueError, match="no rows"):
        score_pass_rate(sampler, rows(0), [length_reward], show_progress=False)


def _score_argv(model_dir, data, out, *extra):
    return ["score", "--method", "pass-rate", "--model", str(model_dir), "--dataset", str(data), "--out", str(out)] + [
        "--reward_funcs",
        "test_pass_rate_scoring.length_reward",
        "--num_samples",
        "2",
        "--max_new_tokens",
        "4",
        *extra,
    ]


@pytest.fixture(scope="module")
def model_and_data(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("score")
    tokenizer = text_tokenizer()
    model_dir = tmp / "model"
    build_causal_lm(tokenizer).save_pretrained(model_dir)
    tokenizer.save_pretrained(model_dir)
    data = tmp / "data.jsonl"
    data.write_text("\n".join(json.dumps({"prompt": f"item {i} :", "row_id": i}) for i in range(6)))
    return model_dir, data


def test_what_score_writes_is_what_load_dataset_and_trls_dataset_name_read(model_and_data, tmp_path, capsys):
    model_dir, data = model_and_data
    main(_score_argv(model_dir, data, tmp_path / "out", "--device", "cpu", "--dtype", "float32", "--seed", "2"))
    printed = capsys.readouterr().out
    assert f"--dataset_name {tmp_path / 'out' / 'data'}" in printed
    scored = load_dataset(str(tmp_path / "out" / "data"), split="train")  # what TRL's --dataset_name does
    assert scored.column_names == ["prompt", "row_id", "difficulty"] and len(scored) == 6
    assert pass_rate_samples(scored, "difficulty") == 2  # the tag survives the file: the trainer reads it raw
    # scoring in place: the output folder is the input (the same rows: the job continues), rewritten whole
    main(_score_argv(model_dir, tmp_path / "out" / "data", tmp_path / "out", "--seed", "2"))
    again = load_dataset(str(tmp_path / "out" / "data"), split="train")
    assert again.column_names == ["prompt", "row_id", "difficulty"] and again["difficulty"] == scored["difficulty"]


@pytest.mark.parametrize("flag", [["--layer", "999"], ["--overlays", "ov"], ["--mask_column", "nope"]])
def test_sade_flags_are_refused_under_pass_rate(model_and_data, tmp_path, capsys, flag):
    model_dir, data = model_and_data
    with pytest.raises(SystemExit):
        main(_score_argv(model_dir, data, tmp_path / "o", *flag))
    assert f"{flag[0]} only apply to --method sade" in capsys.readouterr().err


def _score_command(model_dir, data, out, *extra):
    return main(
        ["score", "--method", "pass-rate", "--model", str(model_dir), "--dataset", str(data), "--out", str(out)]
        + ["--reward_funcs", "test_pass_rate_scoring.length_reward", "--num_samples", "2", "--max_new_tokens", "4"]
        + list(extra)
    )


def test_new_weights_at_the_same_path_are_another_job_and_a_path_spelt_otherwise_is_the_same(
    tmp_path, capsys, monkeypatch
):
    tokenizer = text_tokenizer()
    model_dir = tmp_path / "model"
    build_causal_lm(tokenizer, seed=0).save_pretrained(model_dir)
    tokenizer.save_pretrained(model_dir)
    data = tmp_path / "data.jsonl"
    data.write_text("\n".join(json.dumps({"prompt": f"item {i} :", "row_id": i}) for i in range(4)))
    _score_command(model_dir, data, tmp_path / "out")
    monkeypatch.chdir(tmp_path)
    _score_command("./model", data, tmp_path / "out")  # the same weights by another spelling: resumed
    assert "Scored 4 rows" in capsys.readouterr().out
    build_causal_lm(tokenizer, seed=1).save_pretrained(model_dir)  # replaced in place
    with pytest.raises(SystemExit):
        _score_command(model_dir, data, tmp_path / "out")
    assert "model_weights" in capsys.readouterr().err


def test_reward_functions_are_known_by_their_source():
    from trl_curriculum.fingerprint import function_fingerprint

    def reward(completions, **kwargs):
        return [1.0 for _ in completions]

    def other(completions, **kwargs):
        return [0.0 for _ in completions]

    assert function_fingerprint(reward) == function_fingerprint(reward)
    assert function_fingerprint(reward) != function_fingerprint(other)
    assert function_fingerprint(Interrupting(3)) == function_fingerprint(Interrupting())  # a class: its code


@pytest.mark.parametrize("column", ["prompt", "row_id"])
def test_the_difficulty_is_not_written_over_a_column_the_data_uses(tmp_path, capsys, column):
    tokenizer = text_tokenizer()
    model_dir = tmp_path / "model"
    build_causal_lm(tokenizer).save_pretrained(model_dir)
    tokenizer.save_pretrained(model_dir)
    data = tmp_path / "data.jsonl"
    data.write_text("\n".join(json.dumps({"prompt": f"item {i} :", "row_id": i}) for i in range(4)))
    with pytest.raises(SystemExit):
        _score_command(model_dir, data, tmp_path / "out", "--difficulty_column", column)
    assert f"already has a {column!r} column" in capsys.readouterr().err
    if column == "row_id":  # asked for in so many words: replaced
        _score_command(model_dir, data, tmp_path / "out", "--difficulty_column", column, "--overwrite_column")
        assert load_dataset(str(tmp_path / "out" / "data"), split="train").column_names == ["prompt", "row_id"]
    # scoring its own output again replaces the column it wrote, without the flag
    _score_command(model_dir, data, tmp_path / "first")
    _score_command(model_dir, tmp_path / "first" / "data" / "train.parquet", tmp_path / "second")
    assert "Scored 4 rows" in capsys.readouterr().out


@pytest.mark.parametrize(
    "name, problem",
    [
        ("empty.jsonl", "is empty"),
        ("empty_disk", "is empty"),  # save_to_disk of no rows: no data file at all
        ("filtered_disk", "is empty"),  # filtered down to no rows: a data file of none
        ("missing.jsonl", "does not exist"),
        ("./no/such/folder", "does not exist"),
        # where the JSON breaks, found by us: pyarrow's own errors may name no row ("document was truncated")
        ("torn.jsonl", "line 2, column 17 (row 1): Unterminated string"),
        ("gap_then_torn.jsonl", "line 3, column 16 (row 1): Expecting ',' delimiter"),
        ("not_utf8.jsonl", "line 2, column 13 (row 1): not UTF-8"),
        ("torn_array.json", "line 3, column 1: Expecting ',' delimiter"),  # one document: parsed whole
        ("list_row.jsonl", "line 2 (row 1): a JSON list, where a row is an object"),
        ("deep_row.jsonl", "line 2 (row 1): arrays or objects nested too deeply"),  # not a RecursionError
    ],
)
def test_a_dataset_that_cannot_load_is_named(tmp_path, capsys, caplog, monkeypatch, name, problem):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty.jsonl").write_text("")
    (tmp_path / "torn.jsonl").write_text('{"prompt": "a", "row_id": 0}\n{"prompt": "b", "row')
    (tmp_path / "gap_then_torn.jsonl").write_text('{"prompt": "a", "row_id": 0}\n\n{"prompt": "b" "row_id": 1}\n')
    (tmp_path / "not_utf8.jsonl").write_bytes(b'{"prompt": "a", "row_id": 0}\n{"prompt": "\xe9", "row_id": 1}\n')
    (tmp_path / "list_row.jsonl").write_text('{"prompt": "a", "row_id": 0}\n[1, 2]\n')
    (tmp_path / "deep_row.jsonl").write_text('{"prompt": "a", "row_id": 0}\n' + "[" * 100_000 + "]" * 100_000 + "\n")
    (tmp_path / "torn_array.json").write_text('[{"prompt": "a", "row_id": 0},\n{"prompt": "b", "row_id": 1}\n')
    Dataset.from_dict({"prompt": [], "row_id": []}).save_to_disk(str(tmp_path / "empty_disk"))
    rows(2).filter(lambda row: False).save_to_disk(str(tmp_path / "filtered_disk"))
    with pytest.raises(SystemExit):
        _score_command(tmp_path, name, tmp_path / "out")
    error = capsys.readouterr().err
    assert name in error and problem in error and "Traceback" not in error
    # datasets' builders log their own ERROR line ("Failed to load JSON from file ...") as they fail: held back
    assert not [record for record in caplog.records if record.name.startswith("datasets.packaged_modules")]


def test_bool_and_zero_dim_tensor_rewards_are_taken_as_trl_takes_them(sampler):
    import torch

    def as_bools(completions, row_id, **kwargs):
        return [r == 0 for r in row_id]

    def as_tensors(completions, row_id, **kwargs):
        return [torch.tensor(1.0 if r == 0 else 0.0) for r in row_id]

    for reward in (as_bools, as_tensors):
        scored = score_pass_rate(sampler, rows(3), [reward], num_samples=2, show_progress=False)
        assert scored["difficulty"] == [0.0, 1.0, 1.0]


def test_score_refuses_an_out_that_is_a_file(tmp_path, capsys):
    (tmp_path / "out").write_text("not a folder")
    with pytest.raises(SystemExit):
        main(_score_argv(tmp_path, tmp_path / "data.jsonl", tmp_path / "out"))
    assert "is a file, not a folder" in capsys.readouterr().err


def test_score_does_not_write_over_a_dataset_that_is_not_its_jobs_output(model_and_data, tmp_path, capsys):
    model_dir, data = model_and_data
    target = tmp_path / "out" / "data" / "train.parquet"
    target.parent.mkdir(parents=True)
    Dataset.from_dict({"prompt": ["someone else's"], "difficulty": [0.5]}).to_parquet(str(target))
    before = target.read_bytes()
    with pytest.raises(SystemExit):  # put there by hand: no job's progress file claims it
        main(_score_argv(model_dir, data, tmp_path / "out"))
    error = capsys.readouterr().err
    assert f"--out {tmp_path / 'out'} already holds a dataset ({target})" in error and "--overwrite" in error
    assert target.read_bytes() == before
    main(_score_argv(model_dir, data, tmp_path / "out", "--overwrite"))
    assert load_dataset(str(target.parent), split="train")["row_id"] == list(range(6))
    main(_score_argv(model_dir, data, tmp_path / "out"))  # the same job again: its own output, replaced
    assert "Scored 6 rows" in capsys.readouterr().out
    # this job's progress file, but other rows in the output: not its own either
    Dataset.from_dict({"prompt": ["someone else's"], "difficulty": [0.5]}).to_parquet(str(target))
    with pytest.raises(SystemExit):
        main(_score_argv(model_dir, data, tmp_path / "out"))
    assert "whose rows are not those the job in" in capsys.readouterr().err


def bad_rows(kind):
    good = [{"prompt": f"item {i} :", "row_id": i} for i in range(4)]
    if kind == "null":
        good[2]["prompt"] = None
    elif kind == "int":
        good = [{"prompt": i, "row_id": i} for i in range(4)]
    elif kind == "message":
        good = [{"prompt": [{"role": "user", "content": f"item {i}"}], "row_id": i} for i in range(4)]
        good[1]["prompt"] = [{"role": "user"}]
    elif kind == "column":
        good = [{"prompt": f"item {i} :"} for i in range(4)]
    return good


@pytest.mark.parametrize(
    "kind, problem",
    [
        ("null", "data.jsonl, row 2: the prompt ('prompt' column) is None"),
        ("int", "data.jsonl, row 0: the prompt ('prompt' column) is 0 (int)"),
        ("message", "data.jsonl, row 1: the prompt ('prompt' column) message 0 has 'content' None, not a string"),
        (
            "column",
            "Reward function test_pass_rate_scoring.length_reward needs the column(s) ['row_id'], which "
            "{data} lacks; its columns are ['prompt']",
        ),
    ],
)
def test_bad_rows_and_missing_reward_columns_are_refused_before_the_model_loads(tmp_path, capsys, kind, problem):
    data = tmp_path / "data.jsonl"
    data.write_text("".join(json.dumps(row) + "\n" for row in bad_rows(kind)))
    with pytest.raises(SystemExit):  # no model at all: what is named is the data, before any loading
        main(_score_argv(tmp_path / "no_model", data, tmp_path / "out"))
    error = capsys.readouterr().err
    assert problem.format(data=data) in error and "Traceback" not in error


def test_the_columns_a_reward_needs_are_its_parameters_without_a_default():
    from trl_curriculum.difficulty.pass_rate import check_scoring_inputs, required_columns

    def reward(completions, answer, prompts, trainer_state, completion_ids, *args, scale=1.0, level, **kwargs):
        return [1.0 for _ in completions]

    assert required_columns(reward) == ["answer", "level"]
    assert required_columns(length_reward) == ["row_id"] and required_columns(Interrupting()) == []
    check_scoring_inputs(rows(2).add_column("answer", ["1", "2"]).add_column("level", [0, 1]), [reward])
    with pytest.raises(ValueError, match=r"needs the column\(s\) \['prompt'\].*passed as `prompts`"):
        check_scoring_inputs(rows(2), [lambda completions, prompt: completions])
