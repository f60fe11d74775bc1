import pytest

from citynav.parsing import parse_completion

GOOD = (
    '<think>The church. {"landmark_bbox": [10, 20, 30, 40]}</think>\n<answer>{"target_location": [123, 456]}</answer>'
)


@pytest.mark.parametrize(
    "completion, box, location, in_think, in_answer",
    [
        (GOOD, (10, 20, 30, 40), (123, 456), True, True),
        (
            '<think>{"landmark_bbox":[1,2,3,4]}</think><answer>{"target_location":[1000,1150]}</answer>',
            (1, 2, 3, 4),
            (1000, 1150),
            True,
            True,
        ),
        (
            '<think>{ "landmark_bbox" : [ 1.5 , 2 ,\n 3e1, 4.25 ] }</think>'
            '<answer>{"target_location": [ -3.5,+7 ]}</answer>',
            (1.5, 2, 30, 4.25),
            (-3.5, 7),
            True,
            True,
        ),
        ('<think>x</think><answer>```json\n{"target_location": [5, 6]}\n```</answer>', None, (5, 6), False, True),
        ('```json\n{"target_location": [5, 6]}\n```', None, (5, 6), False, False),
        (
            '<answer>{"target_location": [1, 2]}</answer><answer>{"target_location": [9, 9]}</answer>',
            None,
            (1, 2),
            False,
            True,
        ),
        (
            '{"landmark_bbox": [1, 2, 3, 4]} <answer>{"target_location": [7, 8]}</answer>',
            (1, 2, 3, 4),
            (7, 8),
            False,
            True,
        ),
        ([{"role": "assistant", "content": GOOD}], (10, 20, 30, 40), (123, 456), True, True),
        (
            [{"role": "assistant", "content": [{"type": "text", "text": GOOD}]}],
            (10, 20, 30, 40),
            (123, 456),
            True,
            True,
        ),
    ],
    ids=[
        "canonical",
        "no-spaces",
        "floats-signs-exponents",
        "fenced-in-answer",
        "fenced-no-tags",
        "two-answers",
        "box-outside-think",
        "conversational",
        "conversational-blocks",
    ],
)
def test_reads_what_the_completion_says(completion, box, location, in_think, in_answer):
    parsed = parse_completion(completion)
    assert parsed.landmark_bbox == (None if box is None else tuple(float(v) for v in box))
    assert parsed.target_location == tuple(float(v) for v in location)
    assert parsed.bbox_in_think is in_think and parsed.location_in_answer is in_answer


@pytest.mark.parametrize(
    "completion, problem",
    [
        ("", "target_location: not found"),
        ("I think it is at the church.", "<answer> block: not found"),
        ('<answer>{"target_location": [1e400, 5]}</answer>', "values out of range"),
        ('<answer>{"target_location": [99999999999, 5]}</answer>', "values out of range"),
        ('<answer>{"target_location": [١٢٣, ٤٥]}</answer>', "target_location: not found"),  # Arabic-Indic digits
        ('<answer>{"target_location": [１２, ３４]}</answer>', "target_location: not found"),  # full-width digits
        ('<answer>{"target_location": [12]}</answer>', "target_location: not found"),
        ('<answer>{"target_location": "12, 34"}</answer>', "target_location: not found"),
        ("<think><answer></think></answer>", "target_location: not found"),
        (None, "target_location: not found"),
        (12345, "target_location: not found"),
        ([{"role": "user", "content": GOOD}], "target_location: not found"),  # only the assistant speaks for the model
        ([None, 3, {"role": "assistant", "content": None}], "target_location: not found"),
        ("\x00\ud800 garbage <<<>>> [[[", "target_location: not found"),
    ],
)
def test_never_raises_and_says_what_is_missing(completion, problem):
    parsed = parse_completion(completion)
    assert parsed.target_location is None
    assert any(problem in p for p in parsed.problems), parsed.problems


@pytest.mark.parametrize(
    "completion",
    [
        '<answer>I do not know</answer><answer>{"target_location": [1, 2]}</answer>',
        '<answer>nothing</answer> {"target_location": [1, 2]}',
        '{"target_location": [1, 2]} <answer>nothing</answer>',
    ],
    ids=["second-answer", "after-the-answer", "before-the-answer"],
)
def test_a_failed_first_answer_is_not_rescued(completion):
    parsed = parse_completion(completion)
    assert parsed.target_location is None and not parsed.location_in_answer
    assert "target_location: not found in the first <answer> block" in parsed.problems


def test_a_box_outside_an_existing_think_block_does_not_count():
    parsed = parse_completion('<think>no box</think>{"landmark_bbox": [1, 2, 3, 4]}<answer>x</answer>')
    assert parsed.landmark_bbox is None


@pytest.mark.parametrize(
    "completion",
    [
        '<answer>{"target_location": [' + "7" * 1_000_000 + "</answer>",
        "<think>" * 150_000,
        '"target_location": [' * 50_000,
        '<think>{"landmark_bbox": [1, 2, 3, ' + "9" * 1_000_000,
        '<answer>{"target_location": [' + " " * 1_000_000 + "1",
    ],
    ids=["digit-run", "unclosed-think", "repeated-keys", "box-digit-run", "space-run"],
)
def test_megabyte_completions_of_the_worst_shapes_parse(completion):
    # would take minutes with a backtracking pattern (benchmarks/parsing.py times it); here it must just finish
    parsed = parse_completion(completion)
    assert parsed.target_location is None
