"""SA-DE end to end over a tiny synthetic CityNav dataset: values in [0, 1], resumable, overlays, CLI."""

import json

import numpy as np
import pytest
from datasets import load_from_disk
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
    (tmp_path / PROGRESS_FILE).write_text(
        "\n".join(json.dumps({"row": i, "difficulty": 0.123}) for i in (0, 1, 2)) + "\n"
    )
    scored = score_dataset(estimator, dataset, batch_size=2, out_dir=tmp_path)
    assert scored["difficulty"][:3] == [0.123] * 3
    assert all(v != 0.123 for v in scored["difficulty"][3:])
    lines = (tmp_path / PROGRESS_FILE).read_text().splitlines()
    assert sorted(json.loads(line)["row"] for line in lines) == list(range(len(dataset)))
    again = score_dataset(estimator, dataset, out_dir=tmp_path)  # nothing left to do: the same numbers back
    assert again["difficulty"] == scored["difficulty"]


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
    scored = load_from_disk(str(tmp_path / "scored" / "dataset"))
    assert "difficulty" in scored.column_names and len(list((tmp_path / "ov").glob("*.png"))) == len(dataset)
    main(
        ["plot", "--dataset", str(tmp_path / "scored" / "dataset"), "--out", str(tmp_path / "plots"), "--steps", "50"]
    )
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

    def recording(prompts, images, targets, descriptions=None):
        seen.append((list(prompts), [image.size for image in images], list(targets)))
        return real(prompts, images, targets, descriptions)

    estimator.heatmaps = recording
    try:
        scored = score_dataset(estimator, dataset, batch_size=6, protocol="released", out_dir=tmp_path)
    finally:
        del estimator.heatmaps
    prompts, sizes, targets = seen[0]
    assert prompts == dataset["description"] and targets == [None] * len(dataset)  # the description is the text
    full = [image.size for image in dataset["image"]]
    assert sizes == [(w // 2, h // 2) for w, h in full]
    entries = [json.loads(line) for line in (tmp_path / PROGRESS_FILE).read_text().splitlines()]
    assert {e["target_source"] for e in entries} == {"description"}
    values = np.array(scored["difficulty"])
    assert np.all((values >= 0) & (values <= 1))
    paper = np.array(score_dataset(estimator, dataset, batch_size=6)["difficulty"])
    assert not np.allclose(values, paper)  # a different protocol, a different score
    with pytest.raises(ValueError, match="Unknown SA-DE protocol 'mixed'"):
        score_dataset(estimator, dataset, protocol="mixed")
