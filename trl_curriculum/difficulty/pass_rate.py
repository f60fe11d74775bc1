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

import inspect
import math
from collections.abc import Callable, Sequence

import numpy as np

from ..fingerprint import dataset_fingerprint, folder_fingerprint, function_fingerprint, model_fingerprint
from ..scales import pass_rate_feature
from .progress import ScoringProgress, with_difficulty

PROGRESS_FILE = "pass_rate_progress.jsonl"


def row_seed(seed: int, row: int) -> int:
    """The seed of one row's samples: a function of the run's seed and the row only (never of the batch)."""
    return int(np.random.SeedSequence([int(seed), int(row)]).generate_state(1)[0])


class RowSeededSampling:
    """A transformers logits processor that samples each sequence from its own generator (Gumbel-max:
    ``argmax(logits / T + Gumbel)`` is a draw from ``softmax(logits / T)``), used with ``do_sample=False``.

    Batched generation with one global generator makes a row's samples depend on the batch it landed in;
    here sequence j draws from a generator seeded by ``seeds[j]`` only, so a row scores the same at any
    ``batch_size``. Pure temperature sampling (no top-k/top-p truncation), as TRL's GRPO samples by default.
    """

    def __init__(self, seeds: Sequence[int], temperature: float, device):
        import torch

        self.temperature = float(temperature)
        self.generators = [torch.Generator(device=device).manual_seed(int(s)) for s in seeds]

    def __call__(self, input_ids, scores):
        import torch

        noise = torch.stack(
            [torch.empty(scores.shape[1], device=scores.device).exponential_(generator=g) for g in self.generators]
        )
        return scores.float() / self.temperature - torch.log(noise)


class HFSampler:
    """Sampled completions from a transformers causal LM (left-padded batches, chat template for messages);
    each prompt's samples are seeded by the seed given for it (``RowSeededSampling``)."""

    def __init__(self, model, tokenizer, max_new_tokens: int = 256, temperature: float = 1.0):
        self.model, self.tokenizer = model, tokenizer
        self.max_new_tokens, self.temperature = max_new_tokens, temperature
        self.tokenizer.padding_side = "left"
        if self.tokenizer.pad_token is None:
            self.tokenizer.pad_token = self.tokenizer.eos_token

    def identity(self) -> dict:
        """What decides the samples, for the resume check."""
        return {
            "backend": "transformers",
            "model_weights": model_fingerprint(self.model),  # by content: not the path, which may hold others
            "max_new_tokens": self.max_new_tokens,
            "temperature": self.temperature,
        }

    def __call__(self, prompts: Sequence, samples: int, seeds: Sequence[int]) -> tuple[list[str], list[list[int]]]:
        import torch
        from transformers import LogitsProcessorList

        texts = [
            p
            if isinstance(p, str)
            else self.tokenizer.apply_chat_template(p, add_generation_prompt=True, tokenize=False)
            for p in prompts
        ]
        inputs = self.tokenizer(texts, return_tensors="pt", padding=True, add_special_tokens=False)
        # each prompt repeated once per sample (what num_return_sequences does, which greedy decoding refuses)
        inputs = {k: v.repeat_interleave(samples, dim=0).to(self.model.device) for k, v in inputs.items()}
        sequence_seeds = [row_seed(s, j) for s in seeds for j in range(samples)]
        sampling = RowSeededSampling(sequence_seeds, self.temperature, self.model.device)
        with torch.no_grad():
            output = self.model.generate(
                **inputs,
                max_new_tokens=self.max_new_tokens,
                do_sample=False,
                temperature=None,
                top_k=None,
                top_p=None,
                logits_processor=LogitsProcessorList([sampling]),
                pad_token_id=self.tokenizer.pad_token_id,
            )
        ids = []
        for row in output[:, inputs["input_ids"].shape[1] :].tolist():
            ids.append([t for t in row if t != self.tokenizer.pad_token_id])
        return self.tokenizer.batch_decode(ids, skip_special_tokens=True), ids


class VLLMSampler:
    """Sampled completions from vLLM (``pip install vllm``): ``n`` samples per prompt in one request, each
    request seeded by the seed given for its prompt."""

    def __init__(self, model_path: str, max_new_tokens: int = 256, temperature: float = 1.0, **llm_kwargs):
        import importlib.util

        if importlib.util.find_spec("vllm") is None:
            raise ImportError("The vllm backend needs vLLM: `pip install vllm`, or use the transformers backend.")
        from vllm import LLM

        self.model_path = str(model_path)
        self.llm = LLM(model=self.model_path, **llm_kwargs)
        self.max_new_tokens, self.temperature = max_new_tokens, temperature

    def identity(self) -> dict:
        return {
            "backend": "vllm",
            "model_files": folder_fingerprint(self.model_path),
            "max_new_tokens": self.max_new_tokens,
            "temperature": self.temperature,
        }

    def __call__(self, prompts, samples, seeds):
        from vllm import SamplingParams

        params = [
            SamplingParams(n=samples, max_tokens=self.max_new_tokens, temperature=self.temperature, seed=int(s))
            for s in seeds
        ]
        chats = [p for p in prompts if not isinstance(p, str)]
        if chats and len(chats) != len(prompts):
            raise ValueError("A batch mixes plain and conversational prompts; use one kind per dataset.")
        outputs = self.llm.chat(prompts, params) if chats else self.llm.generate(prompts, params)
        texts = [c.text for out in outputs for c in out.outputs]
        ids = [list(c.token_ids) for out in outputs for c in out.outputs]
        return texts, ids


def function_name(func) -> str:
    """A reward function's import path (what the resume check compares)."""
    name = getattr(func, "__qualname__", None) or getattr(func, "__name__", None) or type(func).__name__
    return f"{getattr(func, '__module__', '?')}.{name}"


# What TRL's GRPOTrainer hands every reward function besides the dataset's columns (its _calculate_rewards); the
# prompt column itself is passed as ``prompts``, never by its own name.
TRAINER_REWARD_ARGUMENTS = frozenset(
    {"prompts", "completions", "completion_ids", "trainer_state", "log_extra", "log_metric", "environments"}
)


def required_columns(func) -> list[str]:
    """The dataset columns a reward function cannot be called without: its named parameters without a default
    (not ``*args``/``**kwargs``), less the arguments the trainer passes itself (``TRAINER_REWARD_ARGUMENTS``)."""
    try:
        parameters = inspect.signature(func).parameters.values()
    except (TypeError, ValueError):  # a builtin or extension callable: nothing to read
        return []
    named = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return [
        p.name
        for p in parameters
        if p.kind in named and p.default is inspect.Parameter.empty and p.name not in TRAINER_REWARD_ARGUMENTS
    ]


def _prompt_problem(prompt) -> str | None:
    """Why ``prompt`` is neither a string nor a list of chat messages (``{"role": str, "content": str}``), or
    None when it is one of them."""
    if isinstance(prompt, str):
        return None
    if not isinstance(prompt, list) or not prompt:
        return f"is {prompt!r:.80} ({type(prompt).__name__})"
    for i, message in enumerate(prompt):
        if not isinstance(message, dict):
            return f"message {i} is {message!r:.80}, not a dict"
        for key in ("role", "content"):
            if not isinstance(message.get(key), str):
                return f"message {i} has {key!r} {message.get(key)!r:.80}, not a string"
    return None


def check_scoring_inputs(dataset, reward_funcs: Sequence[Callable], prompt_column: str = "prompt", source=None):
    """Refuse a dataset the scoring would fail on midway, before any model is loaded: a ``prompt_column`` that
    is missing, a row whose prompt is neither a string nor a list of chat messages ({"role": str, "content":
    str}), or a reward function's required column (``required_columns``) the dataset lacks. Messages name
    ``source`` (the file or folder the dataset came from) when given."""
    name = source or "The dataset"
    if prompt_column not in dataset.column_names:
        raise ValueError(f"{name} has no {prompt_column!r} column; its columns are {dataset.column_names}.")
    for row, prompt in enumerate(dataset[prompt_column]):
        problem = _prompt_problem(prompt)
        if problem is not None:
            raise ValueError(
                f"{name}, row {row}: the prompt ({prompt_column!r} column) {problem}; it must be a string or a list "
                'of chat messages {"role": str, "content": str}.'
            )
    passed = [c for c in dataset.column_names if c != prompt_column]  # the prompt goes as `prompts`
    for func in reward_funcs:
        missing = [c for c in required_columns(func) if c not in passed]
        if missing:
            note = f" (the prompt column {prompt_column!r} is passed as `prompts`)" if prompt_column in missing else ""
            raise ValueError(
                f"Reward function {function_name(func)} needs the column(s) {missing}, which {name} lacks{note}; "
                f"its columns are {dataset.column_names}."
            )


def _reward_values(func, completions, ids, columns, expected: int) -> np.ndarray:
    """One reward function's values for a batch, checked: a list of ``expected`` numbers or None (NaN); a
    non-finite value (NaN, +-inf) counts as None, so it is never a success."""
    name = function_name(func)
    values = func(completions=completions, completion_ids=ids, **columns)
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__len__"):
        raise ValueError(
            f"Reward function {name} returned {type(values).__name__} {values!r:.80}; it must return a list of "
            f"{expected} rewards, one per completion."
        )
    if len(values) != expected:
        raise ValueError(
            f"Reward function {name} returned {len(values)} rewards for {expected} completions; it must return one "
            "per completion (None where it cannot score one)."
        )
    out = np.full(expected, np.nan)
    for i, value in enumerate(values):
        if value is None:
            continue
        if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # a 0-d tensor or array, as TRL takes
            value = value.item()
        if isinstance(value, (bool, np.bool_)):  # TRL's float(reward): True is 1, False 0
            value = float(value)
        if not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"Reward function {name} returned {value!r} for completion {i}: not a number or None.")
        if math.isfinite(value):
            out[i] = float(value)
    return out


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
    """Score every row; returns the dataset with ``difficulty_column`` (replacing an existing one), tagged as a
    pass rate of ``num_samples`` samples in its features (``scales.pass_rate_feature``: a curriculum then reads
    it on the raw scale, its prior worth ``num_samples`` observations).

    A row's samples are seeded by ``row_seed(seed, row)``: its difficulty depends on the row and the seed only,
    not on ``batch_size`` or on where a resumed run restarted. With ``out_dir`` the job (dataset fingerprint,
    model and sampling, rewards, weights, range, samples, seed) heads the progress file, and a rerun with any
    of them changed is refused, naming the difference.

    Prompts that are neither text nor chat messages, and columns a reward function needs that the dataset lacks,
    are refused before anything is sampled (``check_scoring_inputs``). A reward value of None, NaN or +-inf is
    "not scored" for that function; a completion no function scored is not counted; a prompt none of whose
    completions could be scored fails, naming its row.
    """
    check_scoring_inputs(dataset, reward_funcs, prompt_column)
    if len(dataset) == 0:
        raise ValueError("The dataset has no rows: there is nothing to score.")
    if num_samples < 1 or batch_size < 1:
        raise ValueError(f"num_samples and batch_size must be >= 1, got {num_samples} and {batch_size}.")
    low, high = reward_range
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"reward_range must be [low, high] of finite numbers with low < high, got {reward_range}.")
    weights = [float(w) for w in reward_weights] if reward_weights is not None else [1.0] * len(reward_funcs)
    if len(weights) != len(reward_funcs):
        raise ValueError(f"Got {len(weights)} reward weights for {len(reward_funcs)} reward functions.")
    if not all(math.isfinite(w) for w in weights):
        raise ValueError(f"reward_weights must be finite numbers, got {weights}.")
    # what decides the scores, compared on every resume (a pass over the data: only when there is a file)
    job = (
        None
        if out_dir is None
        else {
            "method": "pass-rate",
            "dataset": dataset_fingerprint(dataset, exclude=(difficulty_column,)),
            **(sampler.identity() if hasattr(sampler, "identity") else {"sampler": repr(sampler)}),
            "reward_funcs": [function_name(f) for f in reward_funcs],
            "reward_sources": [function_fingerprint(f) for f in reward_funcs],
            "reward_weights": weights,
            "reward_range": [float(low), float(high)],
            "num_samples": int(num_samples),
            "prompt_column": prompt_column,
            "seed": int(seed),
        }
    )
    progress = ScoringProgress(out_dir, PROGRESS_FILE, len(dataset), job)
    for rows, batch in progress.batches(dataset, batch_size, "Scoring difficulty (pass rate)", show_progress):
        prompts = batch[prompt_column]
        texts, ids = sampler(prompts, num_samples, seeds=[row_seed(seed, row) for row in rows])
        expected = len(rows) * num_samples
        if len(texts) != expected:
            raise RuntimeError(
                f"The sampler returned {len(texts)} completions for {len(rows)} prompts x {num_samples}."
            )
        conversational = not isinstance(prompts[0], str)
        completions = [[{"role": "assistant", "content": t}] for t in texts] if conversational else texts
        columns = {name: [v for v in batch[name] for _ in range(num_samples)] for name in batch.column_names}
        columns["prompts"] = columns.pop(prompt_column)
        total = np.zeros(expected)
        scored = np.zeros(expected, dtype=bool)
        for func, weight in zip(reward_funcs, weights):
            values = _reward_values(func, completions, ids, columns, expected)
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
    return with_difficulty(dataset, difficulty_column, progress.values(), pass_rate_feature(num_samples))
