import pytest
from datasets import load_from_disk

from citynav.cli import main


def test_synth_build_render_from_the_command_line(tmp_path, capsys):
    root = tmp_path / "city"
    main(["synth", "--out", str(root), "--maps", "1", "--episodes", "5", "--size-m", "70"])
    main(["build", "--root", str(root), "--split", "train_seen", "--out", str(tmp_path / "ds"), "--max-pixels", "10000"])
    dataset = load_from_disk(str(tmp_path / "ds"))
    assert len(dataset) == 4 and dataset[0]["image"].size[0] * dataset[0]["image"].size[1] <= 10000
    key = dataset[0]["episode_id"]
    main(["render", "--root", str(root), "--episode", key, "--out", str(tmp_path / "map.png"), "--max-pixels", "40000"])
    assert (tmp_path / "map.png").stat().st_size > 1000
    assert f"Rendered {key}" in capsys.readouterr().out


def test_cli_errors_are_one_line_and_name_the_problem(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["build", "--root", str(tmp_path / "missing"), "--split", "val_seen", "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2
    assert "missing is not a directory: expected a CityNav data root" in capsys.readouterr().err
