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
