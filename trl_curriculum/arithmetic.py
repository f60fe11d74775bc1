"""A procedurally generated arithmetic task with a known difficulty, and two answer-matching rewards.

The smallest dataset a curriculum can act on: sums and differences whose difficulty grows with the number of
operands and digits. It is the text recipe's embedded default (no downloads) and shows the shape any
user dataset needs: a ``prompt``, the columns the reward reads (``answer``), and a ``difficulty`` column.

Rewards: ``answer_match_reward`` reads the first integer (a model trained to answer with the number);
``last_integer_reward`` reads the last one, for chatty pretrained models that reason before they answer
("17 + 25 = 42."). Both are binary and linear-time, and never raise.
"""

from __future__ import annotations

import re

import numpy as np
from datasets import Dataset

from .completions import completion_text

_INTEGER = re.compile(r"-?\d+")


def arithmetic_dataset(num_rows: int = 512, seed: int = 0) -> Dataset:
    """Rows ``{"prompt", "answer", "difficulty"}``: 2-4 operands of 1-3 digits joined by + and -.

    ``difficulty`` in [0, 1] is ``(operands - 2) / 2 * 0.5 + (digits - 1) / 2 * 0.5``, a property of the problem
    a curriculum can be checked against.
    """
    rng = np.random.default_rng(seed)
    prompts, answers, difficulty = [], [], []
    for _ in range(num_rows):
        operands = int(rng.integers(2, 5))
        digits = int(rng.integers(1, 4))
        values = rng.integers(0, 10**digits, size=operands)
        signs = rng.choice(["+", "-"], size=operands - 1)
        expression = str(values[0]) + "".join(f" {s} {v}" for s, v in zip(signs, values[1:]))
        total = int(values[0]) + sum(int(v) if s == "+" else -int(v) for s, v in zip(signs, values[1:]))
        prompts.append(f"Compute {expression} = ")
        answers.append(str(total))
        difficulty.append(0.5 * (operands - 2) / 2 + 0.5 * (digits - 1) / 2)
    return Dataset.from_dict({"prompt": prompts, "answer": answers, "difficulty": difficulty})


def answer_match_reward(completions, answer, **kwargs) -> list[float]:
    """1.0 when the first integer of the completion equals the row's ``answer``, else 0.0. Never raises."""
    rewards = []
    for completion, expected in zip(completions, answer):
        found = _INTEGER.search(completion_text(completion))
        rewards.append(1.0 if found is not None and found.group(0) == str(expected).strip() else 0.0)
    return rewards


def last_integer(text: str) -> str | None:
    """The last integer written in ``text`` (an optional minus sign and ASCII digits), or None."""
    found = None
    for found in _INTEGER.finditer(text):
        pass
    return None if found is None else found.group(0)


def last_integer_reward(completions, answer, **kwargs) -> list[float]:
    """1.0 when the last integer of the completion equals the row's ``answer`` (free text read as it comes:
    "48 + 7 = 55." earns 1), else 0.0. Never raises."""
    return [
        1.0 if last_integer(completion_text(completion)) == str(expected).strip() else 0.0
        for completion, expected in zip(completions, answer)
    ]
