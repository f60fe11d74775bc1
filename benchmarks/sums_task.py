"""The real-model efficacy setting: addition asked in words of a real pretrained LM, SmolLM2-135M-Instruct.

    user: "What is 48 + 7?"   ->   assistant: "48 + 7 = 55."   (reward 1: the last integer is the sum)

The model (``trl_curriculum.pretrained``: the registry package's GGUF as a plain folder) is chatty and weak at
arithmetic in the way a curriculum needs: at temperature 1 it solves one-digit sums some of the time and larger
ones almost never, and within a short completion budget it often runs out of tokens before it states a result.
Levels of the pool and held-out set, by construction: 0 one digit + one digit, 1 two digits + one, 2 two + two,
3 three + three. What the pool looks like to the model (how many prompts it solves always, never, sometimes) is
the model's own pass rate, measured by ``trl-curriculum score --method pass-rate`` with the reward below; that
column is the curricula's difficulty.

Reward: ``trl_curriculum.arithmetic.last_integer_reward``, binary: 1 when the completion's last integer equals the
answer (free text is read as it comes; nothing asks for a bare number).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
from datasets import Dataset

from trl_curriculum.arithmetic import last_integer_reward
from trl_curriculum.completions import completion_text

# (digits of a, digits of b) per level
LEVELS = {0: (1, 1), 1: (2, 1), 2: (2, 2), 3: (3, 3)}


def _operand(rng, digits: int) -> int:
    low = 0 if digits == 1 else 10 ** (digits - 1)
    return int(rng.integers(low, 10**digits))


def sums_dataset(per_level: int, seed: int, exclude: set[str] | None = None) -> Dataset:
    """``per_level`` distinct problems of each level: rows ``{"prompt" (one user message), "answer", "level"}``.

    ``exclude``: questions to leave out (the held-out set's, so the pool never trains on them).
    """
    rng = np.random.default_rng(seed)
    rows, seen = [], set(exclude or ())
    for level, (da, db) in LEVELS.items():
        made = 0
        while made < per_level:
            a, b = _operand(rng, da), _operand(rng, db)
            question = f"What is {a} + {b}?"
            if question in seen:
                continue
            seen.add(question)
            rows.append({"prompt": [{"role": "user", "content": question}], "answer": str(a + b), "level": level})
            made += 1
    order = rng.permutation(len(rows))
    return Dataset.from_list([rows[i] for i in order])


def questions(dataset: Dataset) -> set[str]:
    return {row[0]["content"] for row in dataset["prompt"]}


def pass_rate_column(model_path, pool: Dataset, workdir, samples: int, max_new_tokens: int, seed: int = 0):
    """The pool's difficulty as a user gets it: ``trl-curriculum score --method pass-rate`` with the same model
    and reward, run as the command (its progress file makes a rerun resume). Returns the scored pool, loaded the
    way TRL's scripts load ``--dataset_name`` (its difficulty column tagged as a pass rate)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    source = workdir / "pool.jsonl"
    with open(source, "w", encoding="utf-8") as f:
        for row in pool:
            f.write(json.dumps(row) + "\n")
    command = [
        *(sys.executable, "-m", "trl_curriculum.cli", "score", "--method", "pass-rate"),
        *("--model", str(model_path), "--dataset", str(source), "--out", str(workdir / "scored")),
        *("--reward_funcs", "trl_curriculum.arithmetic.last_integer_reward"),
        *("--num_samples", str(samples), "--max_new_tokens", str(max_new_tokens), "--batch_size", "8"),
        *("--seed", str(seed)),
    ]
    subprocess.run(command, check=True, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    from datasets import load_dataset

    scored = load_dataset(str(workdir / "scored" / "data"), split="train")  # what TRL's --dataset_name reads
    if scored["answer"] != pool["answer"]:
        raise RuntimeError("The scored dataset's rows are not the pool's, in order.")
    return scored


@torch.no_grad()
def greedy_answers(model, tokenizer, dataset: Dataset, max_new_tokens: int, batch_size: int = 64) -> list[str]:
    was_training = model.training
    model.eval()
    side, tokenizer.padding_side = tokenizer.padding_side, "left"
    texts = []
    prompts = [tokenizer.apply_chat_template(p, add_generation_prompt=True, tokenize=False) for p in dataset["prompt"]]
    for start in range(0, len(prompts), batch_size):
        enc = tokenizer(
            prompts[start : start + batch_size], return_tensors="pt", padding=True, add_special_tokens=False
        )
        out = model.generate(
            **enc.to(model.device),
            max_new_tokens=max_new_tokens,
            do_sample=False,
            temperature=None,
            top_k=None,
            top_p=None,
            pad_token_id=tokenizer.pad_token_id,
        )
        texts += tokenizer.batch_decode(out[:, enc["input_ids"].shape[1] :], skip_special_tokens=True)
    tokenizer.padding_side = side
    model.train(was_training)
    return texts


def held_out_scores(model, tokenizer, dataset: Dataset, max_new_tokens: int) -> dict:
    """Greedy accuracy on the held-out set, overall (``reward``: the binary reward's mean) and per level."""
    texts = greedy_answers(model, tokenizer, dataset, max_new_tokens)
    correct = np.array(last_integer_reward([completion_text(t) for t in texts], list(dataset["answer"])))
    levels = np.array(dataset["level"])
    scores = {"reward": float(correct.mean()), "success": float(correct.mean())}
    for level in LEVELS:
        scores[f"level{level}_accuracy"] = float(correct[levels == level].mean())
    scores["hard_reward"] = scores[f"level{max(LEVELS)}_accuracy"]
    return scores
