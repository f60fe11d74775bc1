"""Files written whole or not at all: a writer that fails midway leaves the earlier file and no temporary one."""

import pytest

from trl_curriculum.files import replace_atomically, write_atomic


def test_a_write_that_fails_midway_leaves_the_earlier_file_whole_and_no_partial(tmp_path):
    target = write_atomic(tmp_path / "data.parquet", b"earlier rows")

    def dies_midway(partial):
        partial.write_bytes(b"half of the new ro")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        replace_atomically(target, dies_midway)
    assert target.read_bytes() == b"earlier rows" and sorted(p.name for p in tmp_path.iterdir()) == ["data.parquet"]
    replace_atomically(target, lambda partial: partial.write_bytes(b"new rows"))
    assert target.read_bytes() == b"new rows" and len(list(tmp_path.iterdir())) == 1
