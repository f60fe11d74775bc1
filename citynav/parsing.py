"""Completion -> landmark box and target location: the one parser shared by rewards and evaluation.

Model output is data: ``parse_completion`` never raises. It reads plain strings and conversational
completions (lists of messages), ``<think>`` / ``<answer>`` blocks, and the two JSON fields of the paper's
format with any whitespace, integers or floats (signs, decimals, exponents), inside code fences or not::

    <think> ... {"landmark_bbox": [x1, y1, x2, y2]} ... </think>
    <answer>{"target_location": [x, y]}</answer>

Rules: the first complete ``<think>`` and the first complete ``<answer>`` block count (a second answer cannot
rescue a first); each field is taken from its block when it is there, else from anywhere in the text (and the
result says it was outside). Only ASCII digits count, and a non-finite or absurdly large number (|v| > 1e6 px)
makes the field missing, with the reason in ``problems``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from trl_curriculum.completions import completion_text

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_THINK = re.compile(r"<think>(.*?)</think>", re.DOTALL | re.ASCII)
_ANSWER = re.compile(r"<answer>(.*?)</answer>", re.DOTALL | re.ASCII)
_LOCATION = re.compile(rf"[\"']?target_location[\"']?\s*:\s*\[\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\]", re.ASCII)
_BOX = re.compile(
    rf"[\"']?landmark_bbox[\"']?\s*:\s*\[\s*({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\]", re.ASCII
)
MAX_ABS_PX = 1e6


@dataclass(frozen=True)
class ParsedCompletion:
    """What a completion said, and what it failed to say.

    Args:
        text: The completion's text.
        think / answer: Contents of the first complete block, or None.
        landmark_bbox: ``(x1, y1, x2, y2)`` pixels, or None.
        target_location: ``(x, y)`` pixels, or None.
        bbox_in_think / location_in_answer: Whether each field sat in its block.
        problems: Human-readable reasons for everything missing.
    """

    text: str
    think: str | None
    answer: str | None
    landmark_bbox: tuple[float, float, float, float] | None
    target_location: tuple[float, float] | None
    bbox_in_think: bool
    location_in_answer: bool
    problems: tuple[str, ...]

    @property
    def has_both_blocks(self) -> bool:
        return self.think is not None and self.answer is not None


def _numbers(match, problems: list[str], field: str) -> tuple[float, ...] | None:
    try:
        values = tuple(float(v) for v in match.groups())
    except (TypeError, ValueError):
        problems.append(f"{field}: unreadable numbers")
        return None
    if not all(math.isfinite(v) and abs(v) <= MAX_ABS_PX for v in values):
        problems.append(f"{field}: values out of range {match.group(0)[:60]!r}")
        return None
    return values


def _field(pattern, block: str | None, text: str, problems: list[str], field: str):
    """``(values, inside_block)``: the first match in ``block``, else the first anywhere in ``text``."""
    for where, inside in ((block, True), (text, False)):
        if where is None:
            continue
        match = pattern.search(where)
        if match is not None:
            return _numbers(match, problems, field), inside
    problems.append(f"{field}: not found")
    return None, False


def parse_completion(completion) -> ParsedCompletion:
    """Parse one completion (str or messages). Never raises."""
    try:
        text = completion_text(completion)
    except Exception as error:  # noqa: BLE001 - model output must never crash a reward or an evaluation
        text = ""
        problems = [f"unreadable completion: {type(error).__name__}"]
    else:
        problems = []
    think_match, answer_match = _THINK.search(text), _ANSWER.search(text)
    think = think_match.group(1) if think_match else None
    answer = answer_match.group(1) if answer_match else None
    if think is None:
        problems.append("<think> block: not found")
    if answer is None:
        problems.append("<answer> block: not found")
    box, bbox_in_think = _field(_BOX, think, text, problems, "landmark_bbox")
    location, location_in_answer = _field(_LOCATION, answer, text, problems, "target_location")
    return ParsedCompletion(
        text=text,
        think=think,
        answer=answer,
        landmark_bbox=box,
        target_location=location,
        bbox_in_think=bbox_in_think and box is not None,
        location_in_answer=location_in_answer and location is not None,
        problems=tuple(problems),
    )
