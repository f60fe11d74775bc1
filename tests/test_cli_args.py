"""How a command ends (``trl_curriculum.cli_args.run_command``), in one process: a refusal is one line, status 2,
recorded for the launcher, even when the process group will not end; anything else is a crash with its traceback.
The two-process runs of the same paths are in ``test_recipes.py``."""

import json

import pytest

from trl_curriculum import cli_args


def refuse():
    raise ValueError("column 'answer' holds strs")


def test_a_refusal_is_its_line_with_status_2_and_the_launcher_s_record(tmp_path, monkeypatch, capsys):
    error_file = tmp_path / "error.json"
    monkeypatch.setenv("TORCHELASTIC_ERROR_FILE", str(error_file))
    ended = []
    monkeypatch.setattr(cli_args, "end_process_group", lambda wait_for_peers=True: ended.append(wait_for_peers))
    with pytest.raises(SystemExit) as exit_info:
        cli_args.run_command(refuse, "trl-curriculum grpo")
    assert exit_info.value.code == 2 and ended == [False]  # freed without waiting for ranks that did not refuse
    assert capsys.readouterr().err == "trl-curriculum grpo: column 'answer' holds strs\n"
    record = json.loads(error_file.read_text())["message"]
    assert record["message"] == "trl-curriculum grpo: column 'answer' holds strs"
    assert int(record["extraInfo"]["timestamp"]) > 0


def test_a_group_that_will_not_end_after_a_refusal_is_a_second_line_not_a_traceback(monkeypatch, capsys):
    monkeypatch.delenv("TORCHELASTIC_ERROR_FILE", raising=False)

    def broken_end(wait_for_peers=True):
        raise RuntimeError("gloo: connection reset")

    monkeypatch.setattr(cli_args, "end_process_group", broken_end)
    with pytest.raises(SystemExit) as exit_info:
        cli_args.run_command(refuse, "prog")
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "prog: column 'answer' holds strs",
        "prog: the process group could not be ended after the refusal: RuntimeError('gloo: connection reset')",
    ]


def test_a_crash_is_not_a_refusal_and_a_finished_run_waits_for_its_peers(monkeypatch):
    ended = []
    monkeypatch.setattr(cli_args, "end_process_group", lambda wait_for_peers=True: ended.append(wait_for_peers))
    cli_args.run_command(lambda: "a trainer", "prog")
    assert ended == [True]

    def crash():
        raise RuntimeError("a bug")

    with pytest.raises(RuntimeError, match="a bug"):
        cli_args.run_command(crash, "prog")
    assert ended == [True]  # a crash's traceback is the launcher's to report
