import math

import pytest

from citynav.rewards import (
    citynav_reward_funcs,
    format_reward,
    goal_accuracy,
    goal_accuracy_reward,
    landmark_iou_reward,
)


def done(box="[10, 20, 30, 40]", location="[100, 100]"):
    return f'<think>{{"landmark_bbox": {box}}}</think><answer>{{"target_location": {location}}}</answer>'


@pytest.mark.parametrize(
    "distance_m, expected",
    [(0, 1.0), (20, 1.0), (30, math.exp(-1)), (50, math.exp(-3)), (80, math.exp(-6)), (80.01, 0.0)],
)
def test_goal_accuracy_shape_in_metres(distance_m, expected):
    assert goal_accuracy(distance_m) == pytest.approx(expected)


def test_goal_accuracy_reward_is_scale_invariant():
    # 30 m east of the target: 300 px at 0.1 m/px, 60 px at 0.5 m/px
    full = goal_accuracy_reward([done(location="[400, 100]")], target_px=[[100, 100]], metres_per_pixel=[0.1])
    small = goal_accuracy_reward([done(location="[80, 20]")], target_px=[[20, 20]], metres_per_pixel=[0.5])
    assert full == small == [pytest.approx(math.exp(-1))]


def test_goal_accuracy_reward_one_value_per_completion():
    completions = [done(location="[100, 100]"), "no answer", done(location="[100, 2000]"), done(location="[106, 108]")]
    rewards = goal_accuracy_reward(completions, target_px=[[100, 100]] * 4, metres_per_pixel=[0.1] * 4)
    assert rewards == [1.0, 0.0, 0.0, 1.0]


def test_landmark_iou_takes_the_best_ground_truth_box():
    truths = [[[0, 0, 10, 10], [10, 20, 30, 40]]] * 3
    completions = [done(box="[10, 20, 30, 40]"), done(box="[20, 20, 30, 40]"), "nothing"]
    assert landmark_iou_reward(completions, landmark_boxes_px=truths) == [1.0, pytest.approx(0.5), 0.0]


@pytest.mark.parametrize("box", ["[30, 40, 10, 20]", "[10, 20, 10, 20]", "[10, 20, 10, 40]"])
def test_degenerate_boxes_score_zero_without_error(box):
    assert landmark_iou_reward([done(box=box)], landmark_boxes_px=[[[10, 20, 30, 40]]]) == [0.0]
    assert landmark_iou_reward([done()], landmark_boxes_px=[[[5, 5, 5, 5]]]) == [0.0]
    assert landmark_iou_reward([done()], landmark_boxes_px=[[]]) == [0.0]


def test_format_reward_per_completion():
    completions = [
        done(),  # 0.5 + 0.25 + 0.25
        '<think>x</think><answer>{"target_location": [1, 2]}</answer>',  # no box
        '{"landmark_bbox": [1, 2, 3, 4]} <think>x</think><answer>y</answer> {"target_location": [1, 2]}',
        '<answer>{"target_location": [1, 2]}</answer>',  # no think: location in answer only
        "",
    ]
    assert format_reward(completions) == [1.0, 0.75, 0.5, 0.25, 0.0]


def test_composite_set_with_weights():
    funcs, weights = citynav_reward_funcs()
    assert [f.__name__ for f in funcs] == ["goal_accuracy_reward", "landmark_iou_reward", "format_reward"]
    assert weights == [1.0, 1.0, 1.0]
    columns = {"target_px": [[100, 100]], "metres_per_pixel": [0.1], "landmark_boxes_px": [[[10, 20, 30, 40]]]}
    assert sum(f([done()], **columns)[0] * w for f, w in zip(funcs, weights)) == 3.0


def test_goal_success_is_logged_through_trl():
    logged = {}
    goal_accuracy_reward(
        [done(location="[100, 100]"), "x"],
        target_px=[[100, 100]] * 2,
        metres_per_pixel=[0.1] * 2,
        log_metric=lambda name, value: logged.setdefault(name, value),
    )
    assert logged == {"citynav/goal_success": 0.5}
