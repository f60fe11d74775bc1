"""Completion -> landmark box and target location: the one parser shared by rewards and evaluation.

Model output is data: ``parse_completion`` never raises. It reads plain strings and conversational
completions (lists of messages), ``<think>`` / ``<answer>`` blocks, and the two JSON fields of the paper's
format with any whitespace, integers or floats (signs, decimals, exponents), inside code fences or not::

    <think> ... {"landmark_bbox": [x1, y1, x2, y2]} ... </think>
    <answer>{"target_location": [x, y]}</answer>

Rules: the first complete ``<think>`` and the first complete ``<answer>`` block count. A field is read from its
own block (the box from ``<think>``, the location from ``<answer>``) whenever that block is there: a first
answer that says nothing usable is not rescued by a second answer, or by a location elsewhere, so emitting
many answers never pays. Only when the block is missing is the field taken from anywhere in the text (and the
result says it was outside). Within a block the first occurrence counts. Only ASCII digits count, and a
non-finite or absurdly large number (|v| > 1e6 px) makes the field missing, with the reason in ``problems``.

Cost is linear in the completion's length whatever its shape (blocks are found with ``str.find``; the number
pattern cannot split a digit run two ways), and ``parse_completions`` parses a batch once for every reward
that reads it: TRL hands the same completions to each reward function in turn.
"""

from __future__ import annotations

import math
import re
from collections import OrderedDict
from dataclasses import dataclass

from trl_curriculum.completions import completion_text


def _atomic(body: str, name: str) -> str:
    """``(?>body)`` on Python 3.10 too: a lookahead is never re-entered once it has matched, and the
    backreference consumes exactly what it captured, so the engine cannot backtrack into ``body``."""
    return f"(?=(?P<{name}>{body}))(?P={name})"


def _field_pattern(key: str, count: int) -> re.Pattern:
    """``key": [n1, ..., n_count]`` with every number and whitespace run matched atomically: linear in the
    text's length whatever it holds (a digit run is matched one way, never re-split). The key leads the
    pattern, so the search jumps between its occurrences."""
    space = iter(range(10 * count))

    def ws() -> str:
        return _atomic(r"\s*", f"s{next(space)}")

    number = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
    values = "".join(
        ("" if i == 0 else f"{ws()},{ws()}") + f"(?P<v{i}>{_atomic(number, f'n{i}')})" for i in range(count)
    )
    return re.compile(rf"{key}[\"']?{ws()}:{ws()}\[{ws()}{values}{ws()}\]", re.ASCII)


_LOCATION = _field_pattern("target_location", 2)
_BOX = _field_pattern("landmark_bbox", 4)
MAX_ABS_PX = 1e6
# Parsed completions kept for the next reward function of the same batch, bounded in count and characters.
_CACHE_ENTRIES = 4096
_CACHE_CHARS = 1 << 24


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


def first_block(text: str, tag: str) -> str | None:
    """Contents of the first complete ``<tag>...</tag>`` block, or None. Linear: the first opening tag is the
    only candidate, since any closing tag after a later opening one also follows the first."""
    opening, closing = f"<{tag}>", f"</{tag}>"
    start = text.find(opening)
    if start < 0:
        return None
    start += len(opening)
    end = text.find(closing, start)
    return None if end < 0 else text[start:end]


def _numbers(match, problems: list[str], field: str) -> tuple[float, ...] | None:
    try:
        values = tuple(float(match.group(name)) for name in match.re.groupindex if name.startswith("v"))
    except (TypeError, ValueError):
        problems.append(f"{field}: unreadable numbers")
        return None
    if not all(math.isfinite(v) and abs(v) <= MAX_ABS_PX for v in values):
        problems.append(f"{field}: values out of range {match.group(0)[:60]!r}")
        return None
    return values


def _field(pattern, block: str | None, text: str, problems: list[str], field: str, tag: str):
    """``(values, inside_block)``: the first match in ``block`` when there is one, else in the whole ``text``."""
    where = text if block is None else block
    match = pattern.search(where)
    if match is None:
        problems.append(f"{field}: not found" + ("" if block is None else f" in the first <{tag}> block"))
        return None, False
    return _numbers(match, problems, field), block is not None


def _parse_text(text: str, problems: list[str]) -> ParsedCompletion:
    think, answer = first_block(text, "think"), first_block(text, "answer")
    if think is None:
        problems.append("<think> block: not found")
    if answer is None:
        problems.append("<answer> block: not found")
    box, bbox_in_think = _field(_BOX, think, text, problems, "landmark_bbox", "think")
    location, location_in_answer = _field(_LOCATION, answer, text, problems, "target_location", "answer")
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


_recent: OrderedDict[str, ParsedCompletion] = OrderedDict()
_recent_chars = 0


def parse_completion(completion) -> ParsedCompletion:
    """Parse one completion (str or messages). Never raises."""
    global _recent_chars
    try:
        text = completion_text(completion)
    except Exception as error:  # noqa: BLE001 - model output must never crash a reward or an evaluation
        return _parse_text("", [f"unreadable completion: {type(error).__name__}"])
    cached = _recent.get(text)
    if cached is not None:
        return cached
    parsed = _parse_text(text, [])
    _recent[text] = parsed
    _recent_chars += len(text)
    while len(_recent) > _CACHE_ENTRIES or (_recent_chars > _CACHE_CHARS and len(_recent) > 1):
        old, _ = _recent.popitem(last=False)
        _recent_chars -= len(old)
    return parsed


def parse_completions(completions) -> list[ParsedCompletion]:
    """Parse a batch; completions already parsed for another reward of the same batch are not parsed again."""
    return [parse_completion(c) for c in completions]
