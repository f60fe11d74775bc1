"""Pass-rate difficulty (``trl_curriculum.difficulty.pass_rate``): a column in [0, 1] from the tiny model's own
samples, resumable after an interruption, and the ``trl-curriculum score --method pass-rate`` command."""

import json

import pytest
from datasets import Dataset
from factory import text_tokenizer

from trl_curriculum.cli import main
from trl_curriculum.difficulty.pass_rate import HFSampler, score_pass_rate
from trl_curriculum.offline import build_causal_lm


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


def test_an_interrupted_scoring_resumes_where_it_stopped(sampler, tmp_path):
    calls = []

    def dies_on_the_third_batch(completions, **kwargs):
        calls.append(len(completions))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return length_reward(completions, **kwargs)

    with pytest.raises(KeyboardInterrupt):
        score_pass_rate(
            sampler,
            rows(),
            [dies_on_the_third_batch],
            num_samples=4,
            batch_size=3,
            out_dir=tmp_path,
            show_progress=False,
        )
    kept = [json.loads(line) for line in (tmp_path / "pass_rate_progress.jsonl").read_text().splitlines()]
    assert [e["row"] for e in kept] == list(range(6))
    calls.clear()
    resumed = score_pass_rate(
        sampler, rows(), [length_reward], num_samples=4, batch_size=3, out_dir=tmp_path, show_progress=False
    )
    whole = score_pass_rate(sampler, rows(), [length_reward], num_samples=4, batch_size=3, show_progress=False)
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
