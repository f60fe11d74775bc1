"""Pass-rate difficulty for any dataset: ``difficulty = 1 - mean reward`` of a model's own sampled completions.

The estimator beside SA-DE for text tasks (math, code: anything a reward function scores), behind the same
``trl-curriculum score`` command and the same dataset-in, column-out contract: each prompt is answered
``num_samples`` times (batched ``generate``, or vLLM's ``n`` samples per prompt when the backend is ``vllm``),
every completion is scored by the TRL-signature reward functions (``f(prompts, completions, completion_ids,
**columns)``, weights summed), rewards are normalised by ``reward_range`` and clipped to [0, 1], and the
prompt's difficulty is one minus their mean. Resumable like SA-DE scoring: with an ``out_dir`` every finished
batch is appended to ``pass_rate_progress.jsonl`` and a rerun skips the rows already there.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from .progress import ScoringProgress

PROGRESS_FILE = "pass_rate_progress.jsonl"


class HFSampler:
    """Sampled completions from a transformers causal LM (left-padded batches, chat template for messages)."""

    def __init__(self, model, tokenizer, max_new_tokens: int = 256, temperature: float = 1.0):
        self.model, self.tokenizer = model, tokenizer
        self.max_new_tokens, self.temperature = max_new_tokens, temperature
        self.tokenizer.padding_side = "left"
        if self.tokenizer.pad_token is None:
            self.tokenizer.pad_token = self.tokenizer.eos_token

    def __call__(self, prompts: Sequence, samples: int, seed: int = 0) -> tuple[list[str], list[list[int]]]:
        import torch

        torch.manual_seed(seed)
        texts = [
            p
            if isinstance(p, str)
            else self.tokenizer.apply_chat_template(p, add_generation_prompt=True, tokenize=False)
            for p in prompts
        ]
        inputs = self.tokenizer(texts, return_tensors="pt", padding=True, add_special_tokens=False)
        inputs = inputs.to(self.model.device)
        with torch.no_grad():
            output = self.model.generate(
                **inputs,
                max_new_tokens=self.max_new_tokens,
                do_sample=True,
                temperature=self.temperature,
                num_return_sequences=samples,
                pad_token_id=self.tokenizer.pad_token_id,
            )
        ids = []
        for row in output[:, inputs["input_ids"].shape[1] :].tolist():
            ids.append([t for t in row if t != self.tokenizer.pad_token_id])
        return self.tokenizer.batch_decode(ids, skip_special_tokens=True), ids


class VLLMSampler:
    """Sampled completions from vLLM (``pip install vllm``): ``n`` samples per prompt in one request."""

    def __init__(self, model_path: str, max_new_tokens: int = 256, temperature: float = 1.0, **llm_kwargs):
        import importlib.util

        if importlib.util.find_spec("vllm") is None:
            raise ImportError("The vllm backend needs vLLM: `pip install vllm`, or use the transformers backend.")
        from vllm import LLM

        self.llm, self.max_new_tokens, self.temperature = (
            LLM(model=model_path, **llm_kwargs),
            max_new_tokens,
            temperature,
        )

    def __call__(self, prompts, samples, seed=0):
        from vllm import SamplingParams

        params = SamplingParams(n=samples, max_tokens=self.max_new_tokens, temperature=self.temperature, seed=seed)
        chats = [p for p in prompts if not isinstance(p, str)]
        if chats and len(chats) != len(prompts):
            raise ValueError("A batch mixes plain and conversational prompts; use one kind per dataset.")
        outputs = self.llm.chat(prompts, params) if chats else self.llm.generate(prompts, params)
        texts = [c.text for out in outputs for c in out.outputs]
        ids = [list(c.token_ids) for out in outputs for c in out.outputs]
        return texts, ids


def score_pass_rate(
    sampler: Callable[..., tuple[list[str], list[list[int]]]],
    dataset,
    reward_funcs: Sequence[Callable],
    *,
    reward_weights: Sequence[float] | None = None,
    num_samples: int = 8,
    reward_range: tuple[float, float] = (0.0, 1.0),
    prompt_column: str = "prompt",
    difficulty_column: str = "difficulty",
    batch_size: int = 8,
    out_dir=None,
    seed: int = 0,
    show_progress: bool = True,
):
    """Score every row; returns the dataset with ``difficulty_column`` (replacing an existing one).

    Each batch is sampled with the seed ``seed + its first row``, so a resumed run scores its remaining rows
    exactly as an uninterrupted one would.

    A completion whose every reward function returned None is not counted; a prompt none of whose completions
    could be scored fails, naming its row (there is no pass rate to report).
    """
    if prompt_column not in dataset.column_names:
        raise ValueError(f"The dataset has no {prompt_column!r} column; its columns are {dataset.column_names}.")
    if num_samples < 1 or batch_size < 1:
        raise ValueError(f"num_samples and batch_size must be >= 1, got {num_samples} and {batch_size}.")
    low, high = reward_range
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"reward_range must be [low, high] of finite numbers with low < high, got {reward_range}.")
    weights = list(reward_weights) if reward_weights is not None else [1.0] * len(reward_funcs)
    if len(weights) != len(reward_funcs):
        raise ValueError(f"Got {len(weights)} reward weights for {len(reward_funcs)} reward functions.")
    progress = ScoringProgress(out_dir, PROGRESS_FILE)
    for rows, batch in progress.batches(dataset, batch_size, "Scoring difficulty (pass rate)", show_progress):
        prompts = batch[prompt_column]
        texts, ids = sampler(prompts, num_samples, seed=seed + rows[0])
        conversational = not isinstance(prompts[0], str)
        completions = [[{"role": "assistant", "content": t}] for t in texts] if conversational else texts
        columns = {name: [v for v in batch[name] for _ in range(num_samples)] for name in batch.column_names}
        columns["prompts"] = columns.pop(prompt_column)
        total = np.zeros(len(texts))
        scored = np.zeros(len(texts), dtype=bool)
        for func, weight in zip(reward_funcs, weights):
            values = np.array(
                [
                    np.nan if v is None else float(v)
                    for v in func(completions=completions, completion_ids=ids, **columns)
                ]
            )
            scored |= np.isfinite(values)
            total += weight * np.nan_to_num(values, nan=0.0)
        normalised = np.clip((total - low) / (high - low), 0.0, 1.0).reshape(len(rows), num_samples)
        counted = scored.reshape(len(rows), num_samples)
        entries = []
        for row, values, ok in zip(rows, normalised, counted):
            if not ok.any():
                raise ValueError(f"Row {row}: every reward function returned None for all {num_samples} completions.")
            entries.append({"row": row, "difficulty": float(1.0 - values[ok].mean()), "samples": int(ok.sum())})
        progress.record(entries)
    values = progress.values(len(dataset))
    if difficulty_column in dataset.column_names:
        dataset = dataset.remove_columns(difficulty_column)
    return dataset.add_column(difficulty_column, values)
