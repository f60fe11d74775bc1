"""The suite's one fixture factory: tiny offline models, datasets and trainers.

Everything is built from configs with random weights and a tokenizer trained on the spot, so the suite runs
with ``HF_HUB_OFFLINE=1`` and no downloads. Importable from test modules and from scripts that tests launch
(``torch.distributed.run`` workers).
"""

from __future__ import annotations

import functools
import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

from datasets import Dataset  # noqa: E402

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer  # noqa: E402
from trl_curriculum.offline import build_causal_lm, build_tokenizer  # noqa: E402

WORDS = "find the red car near the old church along mill road answer".split()


def text_dataset(num_rows: int = 40, difficulty=None) -> Dataset:
    """Rows with a text prompt, a ``row_id`` (to see what trained) and a ``difficulty`` rising with the row."""
    difficulty = difficulty if difficulty is not None else [i / num_rows for i in range(num_rows)]
    return Dataset.from_dict(
        {
            "prompt": [f"{WORDS[i % len(WORDS)]} item {i} :" for i in range(num_rows)],
            "row_id": list(range(num_rows)),
            "difficulty": list(difficulty),
        }
    )


@functools.lru_cache(maxsize=1)
def text_tokenizer():
    corpus = [" ".join(WORDS)] + [f"item {i} : {' '.join(WORDS[: i % 7])}" for i in range(200)]
    return build_tokenizer(corpus, vocab_size=400)


class StepRecorder:
    """A reward function that records which rows were scored at which optimizer step (and returns noise)."""

    __name__ = "step_recorder"

    def __init__(self):
        self.calls: list[tuple[int, list[int]]] = []

    def __call__(self, completions, row_id, trainer_state, **kwargs):
        self.calls.append((trainer_state.global_step, list(row_id)))
        return [float(len(c) % 3) for c in completions]

    def rows_by_step(self) -> dict[int, list[int]]:
        by_step: dict[int, list[int]] = {}
        for step, rows in self.calls:
            by_step.setdefault(step, []).extend(rows)
        return by_step


def grpo_config(output_dir, **overrides) -> CurriculumGRPOConfig:
    settings = dict(
        output_dir=str(output_dir),
        use_cpu=True,
        per_device_train_batch_size=4,
        num_generations=2,
        max_completion_length=4,
        max_steps=6,
        learning_rate=1e-4,
        logging_steps=1,
        save_strategy="no",
        report_to="none",
        disable_tqdm=True,
        seed=0,
    )
    settings.update(overrides)
    return CurriculumGRPOConfig(**settings)


def grpo_trainer(
    output_dir, dataset=None, reward_funcs=None, trainer_cls=CurriculumGRPOTrainer, args=None, **overrides
):
    """A curriculum trainer on the tiny text model; ``overrides`` go to the config."""
    tokenizer = text_tokenizer()
    return trainer_cls(
        model=build_causal_lm(tokenizer, seed=0),
        args=args if args is not None else grpo_config(output_dir, **overrides),
        reward_funcs=reward_funcs if reward_funcs is not None else StepRecorder(),
        train_dataset=dataset if dataset is not None else text_dataset(),
        processing_class=tokenizer,
    )


def row_reward(completions, row_id, **kwargs):
    """Solved on every fourth row, with a little spread from the completion's length: a reward whose groups differ
    by row, so the model-aware and adaptive curricula have something to track."""
    return [float(r % 4 == 0) + 0.01 * (len(c) % 3) for r, c in zip(row_id, completions)]


def refusing_reward(completions, answer, **kwargs):
    """Refuses its first batch, as a reward that checks its columns refuses a malformed row: a refusal raised in
    the middle of training, with the trainer's model already wrapped for DDP in a multi-process run."""
    raise ValueError(f"refusing_reward: column 'answer' holds {type(answer[0]).__name__}s, not the kind it reads")


def synthetic_city(root, maps: int = 2, episodes: int = 16, size_m: float = 80.0, seed: int = 0):
    """A small synthetic CityNav in the official layout (see ``citynav.synth``)."""
    from citynav.synth import synthesize

    return synthesize(root, seed=seed, num_maps=maps, episodes_per_map=episodes, size_m=size_m)


def tiny_vlm(cache_dir):
    """``(model, processor, path)``: a tiny random Qwen2.5-VL whose tokenizer knows CityNav's prompt."""
    from citynav.prompt import tokenizer_corpus
    from trl_curriculum.offline import tiny_vl

    return tiny_vl(tokenizer_corpus(), cache_dir=cache_dir, max_image_tokens=64)


def citynav_grpo_dataset(city_root, split="train_seen", limit=None, max_pixels=112 * 112):
    from citynav.build import build_dataset
    from citynav.data import CityNav

    return build_dataset(CityNav(city_root), split, max_pixels=max_pixels, limit=limit)
