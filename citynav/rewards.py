"""The paper's composite GRPO reward (following FlightGPT), as TRL reward functions.

Each is ``f(completions, **columns) -> list[float]``, one value per completion, reading the dataset columns
``citynav.build`` writes. Distances are in metres, converted with each row's ``metres_per_pixel``, so a
downscaled map scores the same as the full one:

- ``goal_accuracy_reward``: 1 within ``SUCCESS_RADIUS_M`` (20 m) of the target, then ``exp(-(d - 20) / 10)``,
  0 beyond ``CUTOFF_M`` (80 m): FlightGPT's shape (200 px / 100 px / 800 px at 0.1 m/px);
- ``landmark_iou_reward``: the best IoU of the predicted ``landmark_bbox`` against the named landmarks' boxes;
- ``format_reward``: 0.5 for both ``<think>`` and ``<answer>``, +0.25 for the box inside think, +0.25 for the
  location inside answer, per completion (FlightGPT's returns the last completion's score for the batch).

``citynav_reward_funcs()`` returns the set with its weights (the paper sums them, max 3).
"""

from __future__ import annotations

import math

from .geometry import box_iou, pixel_distance_m
from .parsing import parse_completions

SUCCESS_RADIUS_M = 20.0
DECAY_M = 10.0
CUTOFF_M = 80.0


def goal_accuracy(distance_m: float) -> float:
    """Reward of a predicted location ``distance_m`` metres from the target."""
    if not math.isfinite(distance_m) or distance_m > CUTOFF_M:
        return 0.0
    return math.exp(-(max(distance_m, SUCCESS_RADIUS_M) - SUCCESS_RADIUS_M) / DECAY_M)


def goal_accuracy_reward(completions, target_px, metres_per_pixel, log_metric=None, **kwargs) -> list[float]:
    """Goal accuracy of each completion's ``target_location`` against the row's ``target_px``.

    Inside GRPOTrainer it also logs ``citynav/goal_success``: the fraction of completions within the success
    radius (the training-time counterpart of SR).
    """
    rewards, successes = [], 0
    for parsed, target, mpp in zip(parse_completions(completions), target_px, metres_per_pixel):
        location = parsed.target_location
        if location is None:
            rewards.append(0.0)
            continue
        distance_m = pixel_distance_m(location, target, mpp)
        successes += distance_m <= SUCCESS_RADIUS_M
        rewards.append(goal_accuracy(distance_m))
    if log_metric is not None and rewards:
        log_metric("citynav/goal_success", successes / len(rewards))
    return rewards


def landmark_iou_reward(completions, landmark_boxes_px, **kwargs) -> list[float]:
    """Max IoU of each completion's ``landmark_bbox`` over the row's landmark boxes (0 without either)."""
    rewards = []
    for parsed, boxes in zip(parse_completions(completions), landmark_boxes_px):
        box = parsed.landmark_bbox
        rewards.append(max((box_iou(box, truth) for truth in boxes or ()), default=0.0) if box is not None else 0.0)
    return rewards


def format_reward(completions, **kwargs) -> list[float]:
    """0.5 for both blocks, +0.25 for the box inside ``<think>``, +0.25 for the location inside ``<answer>``."""
    rewards = []
    for parsed in parse_completions(completions):
        score = 0.5 if parsed.has_both_blocks else 0.0
        score += 0.25 if parsed.bbox_in_think else 0.0
        score += 0.25 if parsed.location_in_answer else 0.0
        rewards.append(score)
    return rewards


def citynav_reward_funcs(goal_weight: float = 1.0, landmark_weight: float = 1.0, format_weight: float = 1.0):
    """``(reward_funcs, reward_weights)`` for ``GRPOTrainer``; TRL logs each as ``rewards/<name>/mean``."""
    return [goal_accuracy_reward, landmark_iou_reward, format_reward], [goal_weight, landmark_weight, format_weight]
