"""CurriculumGRPOConfig / CurriculumGRPOTrainer (and the RLOO pair): TRL's trainers with a curriculum sampler.

The only parent behaviour replaced is the choice of training sampler (``_get_train_sampler``); everything else
is TRL's, with three small additions around it:

- ``_prepare_inputs`` notes which chunk of the stream each micro-batch belongs to, so the curriculum's numbers
  (``curriculum/mu``, the mean and std of the difficulty trained at the step) go into TRL's own metrics and
  reach every ``report_to`` backend;
- ``_save_checkpoint`` / ``_load_optimizer_and_scheduler`` store and restore the sampler's state beside the
  trainer state (the same place TRL keeps its adaptive-entropy state), so a resume needs nothing else;
- ``__init__`` validates the difficulty column and the settings, so bad input fails before the first step.

``curriculum="none"`` leaves TRL's ``RepeatSampler`` untouched.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np
from torch.utils.data import IterableDataset
from transformers.trainer_utils import PREFIX_CHECKPOINT_DIR
from trl import GRPOConfig, GRPOTrainer, RLOOConfig, RLOOTrainer

from .layout import ChunkLayout
from .samplers import SAMPLERS, ChunkDraw, CurriculumSampler
from .scales import DIFFICULTY_SCALES
from .schedules import SCHEDULES

CURRICULA = ("none", "uniform", "naive", "gaussian")
CURRICULUM_STATE_NAME = "curriculum_state.json"


@dataclass
class CurriculumArguments:
    """Curriculum settings shared by every curriculum trainer config.

    Args:
        curriculum (`str`, *optional*, defaults to `"none"`):
            How each step's prompts are chosen: `"gaussian"` (SA-GCS), `"naive"` (ranked easy to hard over the
            run), `"uniform"` (random chunks, the paper's Random baseline) or `"none"` (TRL's own sampler).
        difficulty_column (`str`, *optional*, defaults to `"difficulty"`):
            Dataset column with one difficulty per row (higher is harder). Read from the training dataset even when
            `remove_unused_columns=True` strips it from the batches.
        curriculum_mu0 (`float`, *optional*, defaults to `0.0`):
            Gaussian mean at the first step, on the [0, 1] difficulty scale.
        curriculum_sigma (`float`, *optional*, defaults to `0.3`):
            Gaussian standard deviation on the [0, 1] difficulty scale; must be > 0.
        curriculum_schedule (`str`, *optional*, defaults to `"linear"`):
            How mu moves from `curriculum_mu0` to 1: `"linear"` (the paper), `"cosine"` or `"power"`.
        curriculum_power (`float`, *optional*, defaults to `0.5`):
            Exponent p of the `"power"` schedule, mu = mu0 + (1 - mu0) (t / (T - 1))^p.
        curriculum_difficulty_scale (`str`, *optional*, defaults to `"rank"`):
            How difficulties are put on [0, 1]: `"rank"` (quantiles), `"minmax"`, or `"raw"` (as given, must lie in
            [0, 1]: the paper literally).
    """

    curriculum: str = field(
        default="none",
        metadata={
            "help": "How each step's prompts are chosen: 'gaussian' (SA-GCS), 'naive' (ranked easy to hard), "
            "'uniform' (random chunks) or 'none' (TRL's own sampler).",
            "choices": list(CURRICULA),
        },
    )
    difficulty_column: str = field(
        default="difficulty",
        metadata={"help": "Dataset column with one difficulty per row (higher is harder)."},
    )
    curriculum_mu0: float = field(
        default=0.0,
        metadata={"help": "Gaussian mean at the first step, on the [0, 1] difficulty scale."},
    )
    curriculum_sigma: float = field(
        default=0.3,
        metadata={"help": "Gaussian standard deviation on the [0, 1] difficulty scale (> 0)."},
    )
    curriculum_schedule: str = field(
        default="linear",
        metadata={"help": "How mu moves from mu0 to 1 over the run.", "choices": list(SCHEDULES)},
    )
    curriculum_power: float = field(
        default=0.5,
        metadata={"help": "Exponent p of the 'power' schedule: mu = mu0 + (1 - mu0) * progress**p."},
    )
    curriculum_difficulty_scale: str = field(
        default="rank",
        metadata={
            "help": "How difficulties are put on [0, 1]: 'rank' (quantiles), 'minmax', or 'raw' (as given).",
            "choices": list(DIFFICULTY_SCALES),
        },
    )

    def __post_init__(self):
        if self.curriculum not in CURRICULA:
            raise ValueError(f"curriculum must be one of {CURRICULA}, got {self.curriculum!r}.")
        if self.curriculum_schedule not in SCHEDULES:
            raise ValueError(f"curriculum_schedule must be one of {SCHEDULES}, got {self.curriculum_schedule!r}.")
        if self.curriculum_difficulty_scale not in DIFFICULTY_SCALES:
            raise ValueError(
                f"curriculum_difficulty_scale must be one of {DIFFICULTY_SCALES}, "
                f"got {self.curriculum_difficulty_scale!r}."
            )
        if not self.curriculum_sigma > 0:
            raise ValueError(f"curriculum_sigma must be > 0, got {self.curriculum_sigma}.")
        if not 0.0 <= self.curriculum_mu0 <= 1.0:
            raise ValueError(f"curriculum_mu0 must lie in [0, 1], got {self.curriculum_mu0}.")
        if not self.curriculum_power > 0:
            raise ValueError(f"curriculum_power must be > 0, got {self.curriculum_power}.")
        super().__post_init__()


@dataclass
class CurriculumGRPOConfig(CurriculumArguments, GRPOConfig):
    """[`~trl.GRPOConfig`] plus the curriculum settings of [`CurriculumArguments`]."""


@dataclass
class CurriculumRLOOConfig(CurriculumArguments, RLOOConfig):
    """[`~trl.RLOOConfig`] plus the curriculum settings of [`CurriculumArguments`]."""


def read_column(dataset, column: str) -> list:
    """One column of a map-style dataset, or a ``ValueError`` listing the columns it does have."""
    names = getattr(dataset, "column_names", None)
    if names is not None:
        if column not in names:
            raise ValueError(
                f"The training dataset has no {column!r} column (difficulty_column); its columns are {names}. "
                "Add one (e.g. with `trl-curriculum score`) or point difficulty_column at the right one."
            )
        return list(dataset[column])
    values = []
    for row, example in enumerate(dataset):
        if not isinstance(example, dict) or column not in example:
            present = sorted(example) if isinstance(example, dict) else type(example).__name__
            raise ValueError(f"Training example {row} has no {column!r} key (difficulty_column); it has {present}.")
        values.append(example[column])
    return values


class CurriculumTrainerMixin:
    """Adds a curriculum sampler to a TRL trainer that samples in ``RepeatSampler``'s layout (GRPO, RLOO)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.curriculum_sampler: CurriculumSampler | None = None
        self._curriculum_position: tuple[int, int] | None = None
        if self.args.curriculum != "none":
            self.curriculum_sampler = self._build_curriculum_sampler()

    # -- the sampler --------------------------------------------------------------------------------------------
    def _curriculum_layout(self) -> ChunkLayout:
        return ChunkLayout(
            num_rows=len(self.train_dataset),
            prompts_per_chunk=self.args.generation_batch_size // self.num_generations,
            num_generations=self.num_generations,
            repeat_count=self.num_iterations * self.args.steps_per_generation,
            gradient_accumulation_steps=self.args.gradient_accumulation_steps,
        )

    def _build_curriculum_sampler(self) -> CurriculumSampler:
        args = self.args
        if self.train_dataset is None:
            raise ValueError(f"curriculum={args.curriculum!r} needs a train_dataset.")
        if isinstance(self.train_dataset, IterableDataset):
            raise ValueError(
                f"curriculum={args.curriculum!r} needs a map-style dataset (it chooses rows by index); got an "
                "IterableDataset. Load the dataset without streaming, or use curriculum='none'."
            )
        layout = self._curriculum_layout()
        needs_difficulty = args.curriculum != "uniform" or args.difficulty_column in (
            getattr(self.train_dataset, "column_names", None) or []
        )
        difficulty = read_column(self.train_dataset, args.difficulty_column) if needs_difficulty else None
        kwargs = {
            "difficulty_scale": args.curriculum_difficulty_scale,
            "seed": args.data_seed if args.data_seed is not None else args.seed,
            "total_steps": lambda: self.state.max_steps,
            # After a multi-process mid-epoch resume set_epoch is never called: derive the epoch instead.
            "epoch_source": lambda: layout.epoch_of_step(self.state.global_step),
            "difficulty_column": args.difficulty_column,
        }
        if args.curriculum == "gaussian":
            kwargs.update(
                mu0=args.curriculum_mu0,
                sigma=args.curriculum_sigma,
                schedule=args.curriculum_schedule,
                power=args.curriculum_power,
            )
        return SAMPLERS[args.curriculum](layout, difficulty, **kwargs)

    def _get_train_sampler(self, dataset=None):
        if self.curriculum_sampler is None:
            return super()._get_train_sampler(dataset)
        rows = len(self.train_dataset)
        if rows != self.curriculum_sampler.layout.num_rows:
            raise ValueError(
                f"The training dataset changed size after the trainer was built ({rows} rows, the curriculum was "
                f"built for {self.curriculum_sampler.layout.num_rows}). Build a new trainer for a new dataset."
            )
        return self.curriculum_sampler

    # -- which chunk is training --------------------------------------------------------------------------------
    def train(self, *args, **kwargs):
        self._curriculum_position = None  # re-derived from the (possibly resumed) global step at the first batch
        return super().train(*args, **kwargs)

    def _current_chunk(self) -> ChunkDraw:
        """The chunk of the micro-batch about to be trained, advancing the stream position by one batch."""
        layout = self.curriculum_sampler.layout
        if self._curriculum_position is None:
            self._curriculum_position = layout.micro_step_at(self.state.global_step)
        epoch, micro = self._curriculum_position
        draw = self.curriculum_sampler.chunk_draw(epoch, micro // layout.repeat_count)
        micro += 1
        if micro == layout.micro_steps_per_epoch:
            epoch, micro = epoch + 1, 0
        self._curriculum_position = (epoch, micro)
        return draw

    def _prepare_inputs(self, generation_batch):
        if self.curriculum_sampler is not None and self.model.training:
            self._log_curriculum(self._current_chunk())
        return super()._prepare_inputs(generation_batch)

    def _log_curriculum(self, draw: ChunkDraw) -> None:
        # One entry per micro-batch: TRL averages a logging window's entries, which weights each chunk by the
        # micro-steps it trains, and every logged step carries the keys even when it generates nothing.
        metrics = self._metrics["train"]
        if draw.mu is not None:
            metrics["curriculum/mu"].append(draw.mu)
        if draw.difficulty is not None:
            metrics["curriculum/difficulty_mean"].append(float(np.mean(draw.difficulty)))
            metrics["curriculum/difficulty_std"].append(float(np.std(draw.difficulty)))

    # -- checkpoints --------------------------------------------------------------------------------------------
    def _save_checkpoint(self, model, trial):
        super()._save_checkpoint(model, trial)
        if self.curriculum_sampler is not None and self.args.should_save:
            folder = os.path.join(
                self._get_output_dir(trial=trial), f"{PREFIX_CHECKPOINT_DIR}-{self.state.global_step}"
            )
            with open(os.path.join(folder, CURRICULUM_STATE_NAME), "w", encoding="utf-8") as f:
                json.dump(self.curriculum_sampler.state_dict(), f, indent=2)

    def _load_optimizer_and_scheduler(self, checkpoint):
        super()._load_optimizer_and_scheduler(checkpoint)
        if self.curriculum_sampler is None or checkpoint is None:
            return
        path = os.path.join(checkpoint, CURRICULUM_STATE_NAME)
        if not os.path.exists(path):
            raise FileNotFoundError(
                f"{path} is missing: this checkpoint was not written by a curriculum={self.args.curriculum!r} run, "
                "so resuming cannot continue its curriculum."
            )
        with open(path, encoding="utf-8") as f:
            self.curriculum_sampler.load_state_dict(json.load(f))


class CurriculumGRPOTrainer(CurriculumTrainerMixin, GRPOTrainer):
    """[`~trl.GRPOTrainer`] whose prompts follow the curriculum of a [`CurriculumGRPOConfig`].

    Swap it for `GRPOTrainer` (and `CurriculumGRPOConfig` for `GRPOConfig`) and pass `--curriculum gaussian`.
    """


class CurriculumRLOOTrainer(CurriculumTrainerMixin, RLOOTrainer):
    """[`~trl.RLOOTrainer`] whose prompts follow the curriculum of a [`CurriculumRLOOConfig`]."""
