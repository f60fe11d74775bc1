"""Every CityNav reward on generated adversarial completions: never raises, one finite value per completion,
inside the reward's documented range; plus a hand-computed table."""

import math
import random

import pytest

from citynav.parsing import parse_completion
from citynav.rewards import format_reward, goal_accuracy_reward, landmark_iou_reward

NUMBERS = [
    "1",
    "-3",
    "+7",
    "1e400",
    "-1e400",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e6",
    "1000001",
    "0.5",
    ".5",
    "5.",
    "1e-300",
    "99999999999999999999",
    "١٢",
    "１２",
    "۳",
    "0x10",
    "1_000",
    "--1",
    "1e",
    "e5",
    "",
    " ",
]
TAGS = ["<think>", "</think>", "<answer>", "</answer>", "<think><think>", "</answer></answer>", "<ANSWER>", "< think>"]


def _number(rng):
    return rng.choice(NUMBERS) if rng.random() < 0.6 else repr(rng.uniform(-2e6, 2e6))


def _field(rng, key, count):
    sep = rng.choice([", ", ",", " , ", ",\n", ";"])
    values = sep.join(_number(rng) for _ in range(rng.choice([count, count, count - 1, count + 1])))
    quote = rng.choice(['"', "'", ""])
    return f"{{{quote}{key}{quote}: [{values}]}}"


def _piece(rng):
    kind = rng.randrange(9)
    if kind == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(40))).decode("latin-1")
    if kind == 1:
        return "".join(
            chr(rng.randrange(0x20, 0x2FFFF))
            for _ in range(rng.randrange(30))
            if not 0xD800 <= rng.randrange(0x10000) < 0xDFFF
        )
    if kind == 2:
        return rng.choice(TAGS)
    if kind == 3:
        return _field(rng, "target_location", 2)
    if kind == 4:
        return _field(rng, "landmark_bbox", 4)
    if kind == 5:
        x1, y1 = rng.uniform(0, 500), rng.uniform(0, 500)  # inverted boxes on purpose, half the time
        x2, y2 = (x1 - rng.uniform(0, 50), y1 - rng.uniform(0, 50)) if rng.random() < 0.5 else (x1 + 20, y1 + 30)
        return f'{{"landmark_bbox": [{x1:.1f}, {y1:.1f}, {x2:.1f}, {y2:.1f}]}}'
    if kind == 6:
        return "```json\n" + _field(rng, "target_location", 2) + "\n```"
    if kind == 7:
        return rng.choice("7 <[{") * rng.choice([10, 1000, 20000])
    return rng.choice(["The church is north.", "\n", "\x00", "\ud800", "answer:", "I do not know"])


def _completion(rng):
    roll = rng.random()
    if roll < 0.03:
        return None
    if roll < 0.05:
        return rng.choice([12345, 3.5, b"<answer>x</answer>", object(), [None, 3], {"role": "user"}])
    text = "".join(_piece(rng) for _ in range(rng.randrange(1, 9)))
    if rng.random() < 0.5:  # the paper's shape, with noise inside and around it
        think = _piece(rng) + (_field(rng, "landmark_bbox", 4) if rng.random() < 0.7 else "")
        answer = _field(rng, "target_location", 2) if rng.random() < 0.8 else _piece(rng)
        text = f"{_piece(rng) if rng.random() < 0.3 else ''}<think>{think}</think><answer>{answer}</answer>{text}"
    if roll < 0.2:
        return [{"role": "assistant", "content": text}]
    if roll < 0.25:
        return [{"role": "assistant", "content": [{"type": "text", "text": text}, {"type": "image"}]}]
    return text


def test_rewards_on_ten_thousand_adversarial_completions():
    rng = random.Random(1234)
    completions = [_completion(rng) for _ in range(10_000)]
    n = len(completions)
    columns = {
        "target_px": [[rng.uniform(0, 500), rng.uniform(0, 500)] for _ in range(n)],
        "metres_per_pixel": [rng.choice([0.1, 0.5, 1.0]) for _ in range(n)],
        "landmark_boxes_px": [
            rng.choice([[], [[10, 20, 30, 40]], [[5, 5, 5, 5], [0, 0, 100, 100]]]) for _ in range(n)
        ],
    }
    goal = goal_accuracy_reward(completions, **columns)
    iou = landmark_iou_reward(completions, **columns)
    fmt = format_reward(completions, **columns)
    assert len(goal) == len(iou) == len(fmt) == n
    for values, allowed in ((goal, None), (iou, None), (fmt, {0.0, 0.25, 0.5, 0.75, 1.0})):
        assert all(isinstance(v, float) and math.isfinite(v) and 0.0 <= v <= 1.0 for v in values)
        if allowed is not None:
            assert set(values) <= allowed
    # the generator reaches every outcome, so the ranges above were exercised, not vacuous
    assert 0 < sum(v > 0 for v in goal) < n and 0 < sum(v > 0 for v in iou) < n and len(set(fmt)) == 5
    for completion in completions[:2000]:
        parsed = parse_completion(completion)
        assert parsed.target_location is None or all(
            math.isfinite(v) and abs(v) <= 1e6 for v in parsed.target_location
        )


GT = {"target_px": [[100.0, 100.0]], "metres_per_pixel": [0.1], "landmark_boxes_px": [[[10, 20, 30, 40]]]}


@pytest.mark.parametrize(
    "completion, goal, iou, fmt",
    [
        (
            '<think>{"landmark_bbox": [10, 20, 30, 40]}</think><answer>{"target_location": [100, 100]}</answer>',
            1.0,
            1.0,
            1.0,
        ),
        # 300 px = 30 m away: exp(-1); the box covers half the truth: IoU 0.5
        (
            '<think>{"landmark_bbox": [20, 20, 30, 40]}</think><answer>{"target_location": [400, 100]}</answer>',
            math.exp(-1),
            0.5,
            1.0,
        ),
        ('<think>x</think><answer>{"target_location": [100, 600]}</answer>', math.exp(-3), 0.0, 0.75),  # 50 m
        ('<answer>{"target_location": [100, 901]}</answer>', 0.0, 0.0, 0.25),  # 80.1 m: past the cutoff
        ('<answer>I do not know</answer><answer>{"target_location": [100, 100]}</answer>', 0.0, 0.0, 0.0),
        ('{"landmark_bbox": [10, 20, 30, 40]} {"target_location": [100, 100]}', 1.0, 1.0, 0.0),  # no blocks at all
        (
            '<think>{"landmark_bbox": [30, 40, 10, 20]}</think><answer>{"target_location": [1e400, 1]}</answer>',
            0.0,
            0.0,
            0.75,
        ),
        ([{"role": "assistant", "content": '<answer>{"target_location": [106, 108]}</answer>'}], 1.0, 0.0, 0.25),
        (None, 0.0, 0.0, 0.0),
    ],
)
def test_hand_computed_rewards(completion, goal, iou, fmt):
    assert goal_accuracy_reward([completion], **GT) == [pytest.approx(goal)]
    assert landmark_iou_reward([completion], **GT) == [pytest.approx(iou)]
    assert format_reward([completion], **GT) == [fmt]
