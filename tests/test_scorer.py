"""SA-DE end to end over a tiny synthetic CityNav dataset: values in [0, 1], resumable, overlays, CLI."""

import json

import numpy as np
import pytest
from datasets import load_dataset
from factory import citynav_grpo_dataset, tiny_vlm

from trl_curriculum.cli import main
from trl_curriculum.difficulty import DifficultyEstimator, score_dataset
from trl_curriculum.difficulty.scorer import PROGRESS_FILE, mask_from


@pytest.fixture(scope="module")
def setup(city_root, vlm_cache):
    model, processor, path = tiny_vlm(vlm_cache)
    return DifficultyEstimator(model.eval(), processor), citynav_grpo_dataset(city_root, limit=6), path


def test_every_row_gets_a_difficulty_in_unit_range_and_overlays(setup, tmp_path):
    estimator, dataset, _ = setup
    scored = score_dataset(estimator, dataset, batch_size=4, overlays_dir=tmp_path / "overlays")
    values = np.array(scored["difficulty"])
    assert len(values) == len(dataset) and np.all((values >= 0) & (values <= 1)) and np.isfinite(values).all()
    overlays = sorted((tmp_path / "overlays").glob("row*.png"))
    assert len(overlays) == len(dataset)


def test_resume_skips_rows_already_scored(setup, tmp_path):
    estimator, dataset, _ = setup
    real, calls = estimator.heatmaps, []

    def dies_on_the_second_batch(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    estimator.heatmaps = dies_on_the_second_batch
    try:
        with pytest.raises(KeyboardInterrupt):
            score_dataset(estimator, dataset, batch_size=2, out_dir=tmp_path)
    finally:
        del estimator.heatmaps
    lines = (tmp_path / PROGRESS_FILE).read_text().splitlines()
    assert "job" in json.loads(lines[0]) and [json.loads(line)["row"] for line in lines[1:]] == [0, 1]
    kept = [json.loads(line)["difficulty"] for line in lines[1:]]
    scored = score_dataset(estimator, dataset, batch_size=2, out_dir=tmp_path)
    assert scored["difficulty"][:2] == kept
    assert sorted(json.loads(line)["row"] for line in (tmp_path / PROGRESS_FILE).read_text().splitlines()[1:]) == list(
        range(len(dataset))
    )
    again = score_dataset(estimator, dataset, out_dir=tmp_path)  # nothing left to do: the same numbers back
    assert again["difficulty"] == scored["difficulty"]
    np.testing.assert_allclose(scored["difficulty"], score_dataset(estimator, dataset, batch_size=3)["difficulty"])
    assert scored.features["difficulty"].id == "trl_curriculum.sade"


def test_a_resume_of_another_job_is_refused_naming_the_difference(setup, tmp_path):
    estimator, dataset, _ = setup
    score_dataset(estimator, dataset.select(range(2)), out_dir=tmp_path)
    with pytest.raises(ValueError, match="holds the scores of another job.*dataset:"):
        score_dataset(estimator, dataset.select(range(1, 3)), out_dir=tmp_path)  # other rows, same count
    other = DifficultyEstimator(estimator.model, estimator.processor, layer_fusion="uniform")
    with pytest.raises(ValueError, match="layer_fusion: 'linear' there, 'uniform' now"):
        score_dataset(other, dataset.select(range(2)), out_dir=tmp_path)
    with pytest.raises(ValueError, match="protocol: 'paper' there, 'released' now"):
        score_dataset(estimator, dataset.select(range(2)), out_dir=tmp_path, protocol="released")


def test_bad_columns_fail_before_scoring(setup):
    estimator, dataset, _ = setup
    with pytest.raises(ValueError, match=r"no column\(s\) \['target_mask'\]"):
        score_dataset(estimator, dataset, mask_column="target_mask")
    with pytest.raises(ValueError, match="must be a polygon"):
        mask_from([[1, 2, 3]], (10, 10))


def test_mask_from_polygon_or_array():
    mask = mask_from([[2, 2], [6, 2], [6, 5], [2, 5]], (10, 8))
    assert mask.shape == (8, 10) and mask[3, 4] and not mask[7, 9]
    assert mask_from(np.eye(3), (3, 3)).sum() == 3


def test_score_and_plot_commands(setup, tmp_path, capsys):
    _, dataset, path = setup
    dataset.save_to_disk(str(tmp_path / "ds"))
    main(
        [
            "score",
            "--model",
            str(path),
            "--dataset",
            str(tmp_path / "ds"),
            "--out",
            str(tmp_path / "scored"),
            "--overlays",
            str(tmp_path / "ov"),
            "--batch-size",
            "3",
        ]
    )
    scored = load_dataset(str(tmp_path / "scored" / "data"), split="train")  # what TRL's --dataset_name reads
    assert "difficulty" in scored.column_names and len(list((tmp_path / "ov").glob("*.png"))) == len(dataset)
    assert scored.features["image"] == dataset.features["image"]  # images travel with the rows
    main(["plot", "--dataset", str(tmp_path / "scored" / "data"), "--out", str(tmp_path / "plots"), "--steps", "50"])
    for name in ("difficulty_distribution.png", "sampling_drift.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 5000
    assert "Scored 6 rows" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["plot", "--dataset", str(tmp_path / "ds"), "--out", str(tmp_path / "p2"), "--difficulty-column", "nope"])


def test_cli_speaks_trls_flag_spelling_and_shows_the_subcommands_usage(setup, tmp_path, capsys):
    from trl_curriculum.cli import parser

    for name, sub in parser()._subparsers._group_actions[0].choices.items():
        for action in sub._actions:
            assert action.help, f"trl-curriculum {name} {action.option_strings} has no help"
    _, dataset, _ = setup
    dataset.add_column("hardness", [0.1 * i for i in range(len(dataset))]).save_to_disk(str(tmp_path / "ds"))
    main(["plot", "--dataset", str(tmp_path / "ds"), "--out", str(tmp_path / "p"), "--difficulty_column", "hardness"])
    assert (tmp_path / "p" / "sampling_drift.png").exists()
    with pytest.raises(SystemExit):
        main(["plot", "--dataset", str(tmp_path / "ds"), "--out", str(tmp_path / "p"), "--no_such_flag", "1"])
    err = capsys.readouterr().err
    assert "usage: trl-curriculum plot" in err and "unrecognized arguments: --no_such_flag 1" in err


def test_released_protocol_attends_from_the_description_alone_at_half_size(setup, tmp_path):
    estimator, dataset, _ = setup
    seen = []
    real = estimator.heatmaps

    def recording(prompts, images, targets, descriptions=None, sizes=None):
        seen.append((list(prompts), [image.size for image in images], list(targets), sizes))
        return real(prompts, images, targets, descriptions, sizes)

    estimator.heatmaps = recording
    try:
        scored = score_dataset(estimator, dataset, batch_size=6, protocol="released", out_dir=tmp_path)
    finally:
        del estimator.heatmaps
    prompts, sizes, targets, upsampled_to = seen[0]
    assert prompts == dataset["description"] and targets == [None] * len(dataset)  # the description is the text
    full = [image.size for image in dataset["image"]]
    assert sizes == [(w // 2, h // 2) for w, h in full]
    assert upsampled_to == full  # the patch grid goes to the mask's frame in one resize, as the released code
    entries = [json.loads(line) for line in (tmp_path / PROGRESS_FILE).read_text().splitlines()[1:]]
    assert {e["target_source"] for e in entries} == {"description"}
    values = np.array(scored["difficulty"])
    assert np.all((values >= 0) & (values <= 1))
    paper = np.array(score_dataset(estimator, dataset, batch_size=6)["difficulty"])
    assert not np.allclose(values, paper)  # a different protocol, a different score
    with pytest.raises(ValueError, match="Unknown SA-DE protocol 'mixed'"):
        score_dataset(estimator, dataset, protocol="mixed")


@pytest.mark.parametrize("mu0", ["nan", "5", "-3"])
def test_plot_refuses_a_mean_outside_the_difficulty_axis(setup, tmp_path, capsys, mu0):
    _, dataset, _ = setup
    dataset.add_column("hardness", [0.1 * i for i in range(len(dataset))]).save_to_disk(str(tmp_path / "ds"))
    with pytest.raises(SystemExit):
        main(["plot", "--dataset", str(tmp_path / "ds"), "--out", str(tmp_path / "p"), "--mu0", mu0])
    assert "must be a number in [0, 1]" in capsys.readouterr().err and not (tmp_path / "p").exists()


def _difficulty_csv(path, values):
    path.write_text("prompt,difficulty\n" + "".join(f"q{i},{v}\n" for i, v in enumerate(values)))
    return path


def test_plot_evaluates_a_bounded_number_of_steps_however_long_the_run(tmp_path, monkeypatch):
    from trl_curriculum import plots

    data = _difficulty_csv(tmp_path / "d.csv", [i / 9 for i in range(10)])
    evaluated = []
    real = plots.sampling_drift

    def recording(scaled, mus, sigma, bins=40):
        evaluated.append(list(mus))
        return real(scaled, mus, sigma, bins)

    monkeypatch.setattr(plots, "sampling_drift", recording)
    main(["plot", "--dataset", str(data), "--out", str(tmp_path / "p"), "--steps", "50"])
    assert evaluated[-1] == plots.scheduled_mus(50, 0.0)  # a short run: every step, as before
    main(["plot", "--dataset", str(data), "--out", str(tmp_path / "p"), "--steps", "5000"])
    assert len(evaluated[-1]) == plots.DRIFT_STEPS and evaluated[-1][0] == 0.0 and evaluated[-1][-1] == 1.0
    main(["plot", "--dataset", str(data), "--out", str(tmp_path / "p"), "--steps", str(10**9)])  # no memory for 1e9
    assert len(evaluated[-1]) == plots.DRIFT_STEPS and (tmp_path / "p" / "sampling_drift.png").stat().st_size > 5000
    steps = plots.drawn_steps(10**9)
    assert steps[0] == 0 and steps[-1] == 10**9 - 1 and np.all(np.diff(steps) > 0)


@pytest.mark.parametrize(
    "values, problem",
    [
        (["0.0", "0.1", "0.2", "0.3", "0.4", "0.5", "hard", "0.7"], "row 6: difficulty 'hard' is not a number"),
        (["0.0", "0.1", "", "0.3"], "row 2: difficulty is missing (null: how a NaN or an empty cell is stored)"),
        (["0.0", "0.1", "nan", "0.3"], "row 2: difficulty is missing"),
    ],
)
def test_plot_names_the_file_row_and_value_of_a_bad_difficulty(tmp_path, capsys, values, problem):
    data = _difficulty_csv(tmp_path / "d.csv", values)
    with pytest.raises(SystemExit):
        main(["plot", "--dataset", str(data), "--out", str(tmp_path / "p"), "--scale", "raw"])
    assert f"{data}, column 'difficulty', {problem}" in capsys.readouterr().err


def test_plot_refuses_an_empty_saved_dataset_by_name(tmp_path, capsys):
    from datasets import Dataset

    Dataset.from_dict({"prompt": [], "difficulty": []}).save_to_disk(str(tmp_path / "empty"))
    with pytest.raises(SystemExit):
        main(["plot", "--dataset", str(tmp_path / "empty"), "--out", str(tmp_path / "p")])
    assert f"{tmp_path / 'empty'} is empty: there are no rows to load." in capsys.readouterr().err
