import json

import pytest
from datasets import load_from_disk

from citynav.cli import main


def test_synth_build_render_from_the_command_line(tmp_path, capsys):
    root = tmp_path / "city"
    main(["synth", "--out", str(root), "--maps", "1", "--episodes", "5", "--size_m", "70"])
    main(
        [
            "build",
            "--citynav_root",
            str(root),
            "--split",
            "train_seen",
            "--out",
            str(tmp_path / "ds"),
            "--max_pixels",
            "10000",
        ]
    )
    dataset = load_from_disk(str(tmp_path / "ds"))
    assert len(dataset) == 4 and dataset[0]["image"].size[0] * dataset[0]["image"].size[1] <= 10000
    key = dataset[0]["episode_id"]
    main(
        [
            "render",
            "--citynav_root",
            str(root),
            "--episode",
            key,
            "--out",
            str(tmp_path / "map.png"),
            "--max-pixels",
            "40000",
        ]
    )
    assert (tmp_path / "map.png").stat().st_size > 1000
    assert f"Rendered {key}" in capsys.readouterr().out


def test_cli_errors_are_one_line_and_name_the_problem(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(
            ["build", "--citynav_root", str(tmp_path / "missing"), "--split", "val_seen", "--out", str(tmp_path / "x")]
        )
    assert exit_info.value.code == 2
    assert "missing is not a directory: expected a CityNav data root" in capsys.readouterr().err


@pytest.mark.parametrize(
    "flag, value", [("--limit", "-1"), ("--batch_size", "-1"), ("--queries", "0"), ("--limit", "x")]
)
def test_eval_refuses_sizes_below_one_with_the_subcommands_usage(city_root, tmp_path, capsys, flag, value):
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "eval",
                "--citynav_root",
                str(city_root),
                "--split",
                "val_seen",
                "--policy",
                "oracle",
                "--out",
                str(tmp_path / "e"),
                flag,
                value,
            ]
        )
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: citynav eval" in err and "must be an integer >= 1" in err
    assert not (tmp_path / "e").exists()


def test_build_refuses_a_negative_limit(city_root, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(
            [
                "build",
                "--citynav_root",
                str(city_root),
                "--split",
                "val_seen",
                "--out",
                str(tmp_path / "d"),
                "--limit",
                "-2",
            ]
        )
    assert "usage: citynav build" in capsys.readouterr().err


def test_unknown_flags_show_the_subcommands_usage_and_both_spellings_work(city_root, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["render", "--citynav_root", str(city_root), "--episode", "x:1:0", "--out", "m.png", "--no-such"])
    err = capsys.readouterr().err
    assert "usage: citynav render" in err and "unrecognized arguments: --no-such" in err
    main(["synth", "--out", str(tmp_path / "c"), "--maps", "1", "--episodes", "2", "--size-m", "60"])
    assert (tmp_path / "c" / "map_meta.json").exists()


def test_every_option_of_every_command_has_help():
    from citynav.cli import parser

    commands = parser()._subparsers._group_actions[0].choices
    for name, sub in commands.items():
        for action in sub._actions:
            assert action.help, f"citynav {name} {action.option_strings} has no help"


def test_a_second_evaluation_into_the_same_folder_is_refused_unless_overwrite(city_root, tmp_path, capsys):
    out = str(tmp_path / "eval")
    args = ["eval", "--citynav_root", str(city_root), "--split", "val_seen", "--out", out, "--max_pixels", "40000"]
    main(args + ["--policy", "oracle"])
    first = (tmp_path / "eval" / "summary_val_seen.json").read_text()
    with pytest.raises(SystemExit) as exit_info:
        main(args + ["--policy", "landmark"])
    assert exit_info.value.code == 2 and "already holds results" in capsys.readouterr().err
    assert (tmp_path / "eval" / "summary_val_seen.json").read_text() == first
    main(args + ["--policy", "landmark", "--overwrite"])
    assert '"policy": "landmark"' in (tmp_path / "eval" / "summary_val_seen.json").read_text()


def test_synth_larger_maps_have_enough_landmark_names(tmp_path):
    # the largest map allowed: the most landmarks to name, and its 10 px/m raster is the one that must still fit
    main(["synth", "--out", str(tmp_path / "city"), "--maps", "1", "--episodes", "2", "--size_m", "1000"])
    objects = json.loads((tmp_path / "city" / "cityrefer" / "objects.json").read_text())
    names = [o["name"] for objs in objects.values() for o in objs.values() if o["name"]]
    assert len(names) == len(set(names))  # one landmark per place name: unique on the map


@pytest.mark.parametrize("size", ["1e9", "2000", "50"])
def test_synth_refuses_a_size_it_cannot_make(tmp_path, capsys, size):
    with pytest.raises(SystemExit):
        main(["synth", "--out", str(tmp_path / "city"), "--maps", "1", "--episodes", "2", "--size_m", size])
    assert "size_m must lie in [60, 1000] m" in capsys.readouterr().err


def test_eval_summaries_say_how_they_were_made_and_hold_no_nan(city_root, tmp_path, capsys):
    out = tmp_path / "eval"
    args = ["eval", "--citynav_root", str(city_root), "--split", "val_unseen", "--out", str(out)]
    main(args + ["--policy", "oracle", "--limit", "1", "--tier", "easy", "--max_pixels", "40000"])
    summary = json.loads((out / "summary_val_unseen.json").read_text())
    assert summary["settings"]["max_pixels"] == 40000 and summary["settings"]["limit"] == 1
    assert summary["settings"]["tier"] == "easy" and summary["settings"]["prompt"] == "appendix"
    printed = capsys.readouterr().out
    assert "protocol strict: 0 episode(s) dropped, 0 filtered" in printed and "settings: " in printed
    assert "Evaluating at max_pixels=40000 (given)" in printed


def test_a_policy_error_on_every_episode_writes_null_not_nan(city_root, tmp_path):
    from citynav.data import CityNav
    from citynav.evaluate import evaluate

    def broken(queries):
        raise RuntimeError("no GPU")

    evaluate(CityNav(city_root), "val_seen", broken, max_pixels=40000, protocol="flightgpt", out_dir=tmp_path)
    text = (tmp_path / "summary_val_seen.json").read_text()
    summary = json.loads(text)  # valid JSON: every episode dropped, no mean to report
    assert "NaN" not in text and summary["overall"]["NE"] is None and summary["dropped"] > 0


@pytest.mark.parametrize("flags", [["--max_pixels", "1"], ["--metres_per_pixel", "1e9"]])
def test_eval_refuses_a_resolution_at_which_the_map_cannot_be_read(city_root, tmp_path, capsys, flags):
    with pytest.raises(SystemExit):
        main(
            ["eval", "--citynav_root", str(city_root), "--split", "val_seen", "--out", str(tmp_path / "e")]
            + flags
            + ["--policy", "oracle"]
        )
    assert "coarser than 2.0 m/px" in capsys.readouterr().err


def test_a_trained_model_is_evaluated_at_its_training_resolution(city_root, vlm_cache, tmp_path, capsys):
    import shutil

    from factory import tiny_vlm

    _, _, path = tiny_vlm(vlm_cache)
    model = tmp_path / "run"
    shutil.copytree(path, model)
    (model / "citynav_run.json").write_text(
        json.dumps({"max_pixels": 36000, "metres_per_pixel": None, "prompt": "released"})
    )
    checkpoint = tmp_path / "run-as-checkpoint" / "checkpoint-2"  # run settings one folder up, as TRL saves them
    shutil.copytree(path, checkpoint)
    (checkpoint.parent / "citynav_run.json").write_text((model / "citynav_run.json").read_text())
    for target, name in ((model, "a"), (checkpoint, "b")):
        args = [
            "eval",
            "--citynav_root",
            str(city_root),
            "--split",
            "val_seen",
            "--limit",
            "1",
            "--model",
            str(target),
        ]
        main(args + ["--out", str(tmp_path / name), "--max_new_tokens", "4"])
        settings = json.loads((tmp_path / name / "summary_val_seen.json").read_text())["settings"]
        assert settings["max_pixels"] == 36000 and settings["prompt"] == "released"
        assert "max_pixels=36000 (as trained" in capsys.readouterr().out
    main(args + ["--out", str(tmp_path / "c"), "--max_new_tokens", "4", "--max_pixels", "30000"])  # overridden
    assert json.loads((tmp_path / "c" / "summary_val_seen.json").read_text())["settings"]["max_pixels"] == 30000
