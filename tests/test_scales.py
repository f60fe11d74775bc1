import numpy as np
import pytest

from trl_curriculum.scales import minmax_scale, rank_scale, scale_difficulties, validate_difficulties


def test_rank_scale_spreads_clustered_scores_and_shares_ties():
    clustered = np.array([0.998, 0.9991, 0.9975, 0.9991, 0.999])
    np.testing.assert_allclose(rank_scale(clustered), [0.25, 0.875, 0.0, 0.875, 0.5])


def test_minmax_and_constant_columns():
    np.testing.assert_allclose(minmax_scale(np.array([2.0, 4.0, 3.0])), [0.0, 1.0, 0.5])
    np.testing.assert_allclose(minmax_scale(np.array([7.0, 7.0])), [0.5, 0.5])
    np.testing.assert_allclose(scale_difficulties(np.array([0.1, 0.9]), "raw"), [0.1, 0.9])


@pytest.mark.parametrize(
    "values, scale, message",
    [
        ([0.1, float("nan"), 0.3], "rank", "row 1: difficulty nan is not finite"),
        ([0.1, 0.2, float("inf")], "minmax", "row 2: difficulty inf is not finite"),
        ([0.1, 1.5, 0.2], "raw", r"row 1: difficulty 1.5 is outside \[0, 1\]"),
        ([0.1, -0.2], "raw", r"row 1: difficulty -0.2 is outside"),
        ([0.1, None], "rank", r"row 1: difficulty is missing \(null: how a NaN or an empty cell is stored\)"),
        ([0.1, "hard"], "rank", "row 1: difficulty 'hard' is not a number"),
        # a CSV column read as text because of one word: the word's row, not the first number written as text
        (["0.0", "0.5", "hard", "0.7"], "raw", "row 2: difficulty 'hard' is not a number"),
        (["0.0", "0.5"], "raw", "row 0: difficulty '0.0' is text, not a number"),
        ([0.1, [0.2]], "rank", r"row 1: difficulty \[0.2\] is not a number"),
        (np.array(["0.1", "hard"]), "rank", "row 1: difficulty 'hard' is not a number"),
    ],
)
def test_bad_difficulties_name_row_and_value(values, scale, message):
    with pytest.raises(ValueError, match=message):
        validate_difficulties(values, column="difficulty", scale=scale)


def test_the_file_a_bad_difficulty_came_from_is_named():
    with pytest.raises(ValueError, match=r"^data/str.csv, column 'difficulty', row 1: difficulty 'hard'"):
        validate_difficulties(["0.0", "hard"], source="data/str.csv")
    with pytest.raises(ValueError, match=r"^data/x.parquet, column 'd', row 1: difficulty inf is not finite"):
        validate_difficulties([0.0, float("inf")], column="d", source="data/x.parquet")


def test_raw_outside_range_is_fine_for_rank():
    assert validate_difficulties([3.0, -1.0], scale="rank").tolist() == [3.0, -1.0]
