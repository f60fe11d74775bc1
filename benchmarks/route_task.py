"""A controlled goal-inference task for the curriculum efficacy benchmark, small enough to learn on 2 cores.

Modelled on CityNav's goal inference with the landmark already located: a description composes spatial
relations from an anchor position, the answer is the target's grid position::

    "find the car 2 east , 1 north of 3 5 . answer :"  ->  "5 6"

0-4 relations, offsets 1-3, every position inside the 10 x 10 grid. Difficulty genuinely varies (more relations
and longer offsets mean more to compose). A textual landmark-name lookup (closer to CityNav) did not warm-start
within the time budget on this machine (feasibility study), so the anchor is given by its coordinates.

Reward: ``max(0, 1 - Manhattan distance / 4)``, and 0 unless the completion is exactly two digits then EOS (a
lenient parser gets gamed: completions grow and exact answers collapse).

Difficulty: a real estimator, the warm-started model's own failure rate, ``1 - mean reward`` over 8 sampled
completions per prompt (the "pass rate" curricula use); the recorded proxy ``sum(offsets) + 0.5 * relations`` is
kept beside it for reference.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch
from datasets import Dataset
from tokenizers import Tokenizer, models, pre_tokenizers
from transformers import PreTrainedTokenizerFast, Qwen2Config, Qwen2ForCausalLM

DIRECTIONS = {"east": (1, 0), "west": (-1, 0), "north": (0, 1), "south": (0, -1)}
WORDS = ["find", "the", "car", "of", "answer", ":", ".", ","] + list(DIRECTIONS) + [str(d) for d in range(10)]


def route_dataset(num_rows: int, seed: int) -> Dataset:
    """Rows ``{"prompt", "answer", "proxy_difficulty", "relations"}``."""
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < num_rows:
        x, y = (int(v) for v in rng.integers(0, 10, size=2))
        relations = int(rng.integers(0, 5))
        parts, tx, ty, offsets = [], x, y, 0
        for _ in range(relations):
            name = str(rng.choice(list(DIRECTIONS)))
            step = int(rng.integers(1, 4))
            dx, dy = DIRECTIONS[name]
            tx, ty, offsets = tx + dx * step, ty + dy * step, offsets + step
            parts.append(f"{step} {name}")
        if not (0 <= tx <= 9 and 0 <= ty <= 9):
            continue
        relation = " , ".join(parts) + " of " if parts else ""
        rows.append(
            {
                "prompt": f"find the car {relation}{x} {y} . answer :",
                "answer": f"{tx} {ty}",
                "proxy_difficulty": offsets + 0.5 * relations + float(rng.uniform(0, 0.01)),
                "relations": relations,
            }
        )
    return Dataset.from_list(rows)


def route_tokenizer() -> PreTrainedTokenizerFast:
    """A word-level tokenizer over the task's 22 words (+ padding and end of turn)."""
    vocab = {w: i for i, w in enumerate(["<|endoftext|>", "<|im_end|>"] + WORDS)}
    tokenizer = Tokenizer(models.WordLevel(vocab=vocab, unk_token="<|endoftext|>"))
    tokenizer.pre_tokenizer = pre_tokenizers.WhitespaceSplit()
    wrapped = PreTrainedTokenizerFast(
        tokenizer_object=tokenizer, eos_token="<|im_end|>", pad_token="<|endoftext|>", padding_side="left"
    )
    return wrapped


def route_model(tokenizer, seed: int) -> Qwen2ForCausalLM:
    torch.manual_seed(seed)
    config = Qwen2Config(
        vocab_size=len(tokenizer),
        hidden_size=128,
        intermediate_size=256,
        num_hidden_layers=3,
        num_attention_heads=4,
        num_key_value_heads=2,
        max_position_embeddings=64,
        tie_word_embeddings=True,
        bos_token_id=None,
        eos_token_id=tokenizer.eos_token_id,
        pad_token_id=tokenizer.pad_token_id,
    )
    model = Qwen2ForCausalLM(config)
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    return model


def _answer(ids: list[int], tokenizer) -> tuple[int, int] | None:
    """The two digits of a completion that is exactly ``digit digit EOS``, else None."""
    if len(ids) != 3 or ids[2] != tokenizer.eos_token_id:
        return None
    words = tokenizer.convert_ids_to_tokens(ids[:2])
    if not all(w.isdigit() and len(w) == 1 for w in words):
        return None
    return int(words[0]), int(words[1])


def make_reward(tokenizer, binary: bool = False):
    """The task's reward as a TRL reward function (reads ``completion_ids`` and the ``answer`` column): partial
    credit ``1 - Manhattan / 4`` by default, exact match only (1 or 0) with ``binary``."""

    def route_reward(completions, completion_ids, answer, **kwargs) -> list[float]:
        rewards = []
        for ids, expected in zip(completion_ids, answer):
            got = _answer(list(ids), tokenizer)
            if got is None:
                rewards.append(0.0)
                continue
            ex, ey = (int(v) for v in expected.split())
            distance = abs(got[0] - ex) + abs(got[1] - ey)
            rewards.append(float(distance == 0) if binary else max(0.0, 1.0 - distance / 4.0))
        return rewards

    route_reward.__name__ = "route_exact_reward" if binary else "route_reward"
    return route_reward


def warm_start(model, tokenizer, dataset: Dataset, steps: int, seed: int, batch_size: int = 64, lr: float = 2e-3):
    """Supervised warm start (the paper's SFT before RL) on the easiest 30% by the proxy: a plain loop, loss on
    the answer tokens, AdamW with a one-cycle schedule. Returns the model and its final loss."""
    easy = dataset.sort("proxy_difficulty").select(range(max(1, int(0.3 * len(dataset)))))
    prompts = tokenizer(list(easy["prompt"]), add_special_tokens=False)["input_ids"]
    answers = tokenizer(list(easy["answer"]), add_special_tokens=False)["input_ids"]
    sequences = [p + a + [tokenizer.eos_token_id] for p, a in zip(prompts, answers)]
    width = max(len(s) for s in sequences)
    ids = torch.full((len(sequences), width), tokenizer.pad_token_id)
    labels = torch.full((len(sequences), width), -100)
    mask = torch.zeros((len(sequences), width), dtype=torch.long)
    for i, (p, s) in enumerate(zip(prompts, sequences)):
        ids[i, : len(s)] = torch.tensor(s)
        labels[i, len(p) : len(s)] = torch.tensor(s[len(p) :])
        mask[i, : len(s)] = 1
    generator = torch.Generator().manual_seed(seed)
    optimizer = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=0.0)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimizer, max_lr=lr, total_steps=steps)
    model.train()
    loss = torch.tensor(float("nan"))
    for _ in range(steps):
        batch = torch.randint(0, len(sequences), (batch_size,), generator=generator)
        loss = model(input_ids=ids[batch], attention_mask=mask[batch], labels=labels[batch]).loss
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
    return model, float(loss.detach())


@torch.no_grad()
def completions(
    model, tokenizer, prompts: list[str], samples: int = 1, batch_size: int = 512, seed: int = 0
) -> list[list[list[int]]]:
    """Token ids of the completions (up to EOS, inclusive) of each prompt: greedy when ``samples == 1``."""
    was_training = model.training
    model.eval()
    torch.manual_seed(seed)
    out = []
    for start in range(0, len(prompts), batch_size):
        chunk = prompts[start : start + batch_size]
        enc = tokenizer(chunk, return_tensors="pt", padding=True, add_special_tokens=False)
        generated = model.generate(
            **enc,
            max_new_tokens=4,
            do_sample=samples > 1,
            temperature=1.0 if samples > 1 else None,
            top_k=None,
            top_p=None,
            num_return_sequences=samples,
        )
        new = generated[:, enc["input_ids"].shape[1] :].tolist()
        for i in range(len(chunk)):
            group = []
            for ids in new[i * samples : (i + 1) * samples]:
                cut = ids.index(tokenizer.eos_token_id) + 1 if tokenizer.eos_token_id in ids else len(ids)
                group.append(ids[:cut])
            out.append(group)
    model.train(was_training)
    return out


def pass_rate_difficulty(
    model, tokenizer, dataset: Dataset, samples: int = 8, seed: int = 0, binary: bool = False
) -> list[float]:
    """The estimator: ``1 - mean reward`` of ``samples`` sampled completions of each prompt, by this model."""
    reward = make_reward(tokenizer, binary)
    groups = completions(model, tokenizer, list(dataset["prompt"]), samples=samples, seed=seed)
    return [
        1.0 - float(np.mean(reward(None, group, [answer] * len(group))))
        for group, answer in zip(groups, dataset["answer"])
    ]


def skewed_pool(candidates: Dataset, difficulty: list[float], size: int, seed: int) -> tuple[Dataset, dict]:
    """A pool shaped like real RL pools: ~45% prompts the model already solves (difficulty <= 0.05), ~45% it does
    not (>= 0.95) and ~10% on the frontier between, drawn from ``candidates`` by their estimated difficulty.
    Returns the pool (with its ``difficulty`` column) and its actual composition."""
    d = np.asarray(difficulty)
    kinds = {
        "solved": np.flatnonzero(d <= 0.05),
        "unsolved": np.flatnonzero(d >= 0.95),
        "frontier": np.flatnonzero((d > 0.05) & (d < 0.95)),
    }
    wanted = {"solved": 0.45, "unsolved": 0.45, "frontier": 0.10}
    rng = np.random.default_rng(seed)
    picked, composition = [], {}
    for kind, share in wanted.items():
        rows = rng.permutation(kinds[kind])[: int(round(share * size))]
        picked.append(rows)
        composition[kind] = int(rows.size)
    order = rng.permutation(np.concatenate(picked))
    pool = candidates.select(order.tolist()).add_column("difficulty", d[order].tolist())
    return pool, composition


def held_out_scores(model, tokenizer, dataset: Dataset, thirds: list[np.ndarray], binary: bool = False) -> dict:
    """Greedy reward (the setting's: partial credit or exact match), exact success and the hard third's reward
    on a fixed held-out set."""
    reward = make_reward(tokenizer, binary)
    ids = [group[0] for group in completions(model, tokenizer, list(dataset["prompt"]))]
    values = np.array(reward(None, ids, list(dataset["answer"])))
    return {
        "reward": float(values.mean()),
        "success": float((values == 1.0).mean()),
        "hard_reward": float(values[thirds[2]].mean()),
        "easy_reward": float(values[thirds[0]].mean()),
    }


def difficulty_thirds(dataset: Dataset) -> list[np.ndarray]:
    """Row indices of the held-out set's easy / medium / hard thirds (by the proxy)."""
    order = np.argsort(np.array(dataset["proxy_difficulty"]), kind="stable")
    return list(np.array_split(order, 3))


def clone(model):
    return copy.deepcopy(model)


def auc(steps: list[int], values: list[float]) -> float:
    """Mean of a curve over its step range (trapezoid), so runs of the same budget compare directly."""
    if len(steps) < 2:
        return values[0] if values else math.nan
    return float(np.trapezoid(values, steps) / (steps[-1] - steps[0]))
