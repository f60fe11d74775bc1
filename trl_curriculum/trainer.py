"""CurriculumGRPOTrainer / CurriculumRLOOTrainer: TRL's trainers with a curriculum sampler (their configs, whose
settings are validated when made: ``config.py``).

The parent behaviour replaced is the choice of training sampler (``_get_train_sampler``); everything else is
TRL's, with these additions around it:

- ``__init__`` checks the difficulty column against the dataset and builds the sampler, so bad input fails
  before the first step; under ``curriculum_order="released"`` it first replaces the training set by the
  released code's list (``released_order.py``), which TRL's own sampler then draws from;
- ``_prepare_inputs`` notes which chunk of the stream each micro-batch belongs to, so the curriculum's numbers
  (``curriculum/mu``, the mean and std of the difficulty trained at the step) go into TRL's own metrics and
  reach every ``report_to`` backend;
- ``_calculate_rewards`` hands the rewards TRL has already gathered across ranks to the curriculum (reward
  tracker, adaptive mean, pass-rate belief, level-up rule); every rank sees the same numbers, so the state stays
  identical without extra communication;
- ``_save_rng_state`` (``_save_checkpoint`` under ``save_only_model``) stores the curriculum's state in the
  checkpoint before its trainer state marks it complete, and ``_load_optimizer_and_scheduler`` restores it,
  checking that it continues the same job; ``_load_from_checkpoint`` loads weights that transformers renamed on
  save (``checkpoint_weights.py``);
- ``train`` notes the epochs a resumed run of TRL's own sampler has to replay (below).

``curriculum="none"`` keeps TRL's ``RepeatSampler``, with one fix: a resume replays the permutations of the
epochs already trained on its generator (``train``), as an uninterrupted run draws them. transformers no longer
replays skipped epochs and the sampler's generator is not in the checkpoint's RNG state, so a run resumed in its
second epoch would otherwise repeat the first epoch's prompt order.
"""

from __future__ import annotations

import io
import json
import logging
import math
import os
import zipfile
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import IterableDataset
from transformers.trainer_utils import PREFIX_CHECKPOINT_DIR, get_last_checkpoint
from trl import GRPOTrainer, RLOOTrainer

from .adaptive import AdaptiveMu
from .belief import PassRateBelief
from .checkpoint_weights import load_renamed_weights
from .config import MAX_LIST_STEPS, MODEL_AWARE, belief_settings, update_delay_steps
from .files import write_atomic
from .fingerprint import rows_fingerprint
from .layout import ChunkLayout
from .level_up import LevelUpRule, LevelUpSampler, level_of_rows, task_ids
from .model_aware import LearnabilitySampler, ThompsonSampler
from .online import RewardTracker, normalise_rewards
from .precision import warn_slow_cpu_bf16
from .released_order import ReleasedOrder
from .samplers import SAMPLERS, ChunkDraw, CurriculumSampler
from .scales import (
    pass_rate_samples,
    resolve_scale,
    scale_difficulties,
    scale_like_column,
    validate_difficulties,
)

logger = logging.getLogger(__name__)

CURRICULUM_SAMPLERS = {
    **SAMPLERS,
    LearnabilitySampler.strategy: LearnabilitySampler,
    ThompsonSampler.strategy: ThompsonSampler,
    LevelUpSampler.strategy: LevelUpSampler,
}
CURRICULUM_STATE_NAME = "curriculum_state.json"
CURRICULUM_ARRAYS_NAME = "curriculum_state.npz"


def _with_released_list(config, args: tuple, kwargs: dict) -> tuple[tuple, dict, ReleasedOrder]:
    """The trainer's arguments with the training set replaced by the released list (``released_order.py``)."""
    positional = len(args) > 3  # (model, reward_funcs, args, train_dataset, ...)
    dataset = args[3] if positional else kwargs.get("train_dataset")
    strategy = config.curriculum
    if dataset is None or isinstance(dataset, IterableDataset) or not hasattr(dataset, "select"):
        raise ValueError(
            "curriculum_order='released' replaces the training set by a list of its rows: it needs a map-style "
            f"datasets.Dataset as train_dataset, got {type(dataset).__name__}."
        )
    if any(getattr(cb, "scores_missing_difficulty", False) for cb in kwargs.get("callbacks") or []):
        raise ValueError(
            "curriculum_order='released' writes its list before training, so a DifficultyCallback (scoring at "
            "train begin, or re-scoring while training) cannot change it: score the column first "
            "(`trl-curriculum score`) and drop the callback, or use curriculum_order step."
        )
    difficulty = None
    if strategy != "uniform":
        column = config.difficulty_column
        if column is None:
            raise ValueError(
                f"curriculum_order='released' with curriculum={strategy!r} ranks rows by difficulty before "
                "training, but difficulty_column is none: name the column (e.g. one `trl-curriculum score` wrote)."
            )
        if column not in (dataset.column_names or []):
            raise ValueError(
                f"curriculum_order='released' writes its list before training from column {column!r}, which the "
                f"training set lacks (columns: {dataset.column_names}). Score it first (`trl-curriculum score`); "
                "a DifficultyCallback scores too late for a list written before training."
            )
        scale = resolve_scale(config.curriculum_difficulty_scale, pass_rate_samples(dataset, column) is not None)
        difficulty = scale_difficulties(validate_difficulties(read_column(dataset, column), column, scale), scale)
    completions = config.per_device_train_batch_size * config.world_size * config.gradient_accumulation_steps
    if completions % config.num_generations:
        raise ValueError(
            f"curriculum_order='released' draws a step's prompts: {completions} completions per optimizer step "
            f"(per_device_train_batch_size x processes x gradient_accumulation_steps) is not a multiple of "
            f"num_generations={config.num_generations}."
        )
    list_steps = config.curriculum_list_steps or config.max_steps
    if strategy == "gaussian" and list_steps > MAX_LIST_STEPS:
        raise ValueError(
            f"curriculum_order='released' would write a Gaussian list of {list_steps} steps (max_steps): at most "
            f"{MAX_LIST_STEPS}; set curriculum_list_steps."
        )
    released = ReleasedOrder(
        strategy,
        len(dataset),
        difficulty,
        list_steps=list_steps,
        draws_per_step=completions // config.num_generations,
        mu0=config.curriculum_mu0,
        sigma=config.curriculum_sigma,
        seed=config.data_seed if config.data_seed is not None else config.seed,
    )
    released.settings["shuffle_dataset"] = bool(getattr(config, "shuffle_dataset", True))  # TRL's order over it
    released.settings["data_fingerprint"] = rows_fingerprint(
        dataset, ("prompt", config.difficulty_column) if config.difficulty_column else ("prompt",)
    )
    listed = dataset.select(released.rows.tolist())
    logger.info(
        "curriculum_order='released': training on the %s list of %d rows (from %d), shuffled by TRL's sampler.",
        strategy,
        len(listed),
        len(dataset),
    )
    if positional:
        args = (*args[:3], listed, *args[4:])
    else:
        kwargs = {**kwargs, "train_dataset": listed}
    return args, kwargs, released


def read_column(dataset, column: str, setting: str = "difficulty_column") -> list:
    """One column of a map-style dataset (the one ``setting`` names), or a ``ValueError`` listing the columns it
    does have."""
    names = getattr(dataset, "column_names", None)
    if names is not None:
        if column not in names:
            remedy = (
                "Add one (e.g. with `trl-curriculum score`) or point" if setting == "difficulty_column" else "Point"
            )
            raise ValueError(
                f"The training dataset has no {column!r} column ({setting}); its columns are {names}. "
                f"{remedy} {setting} at the right one."
            )
        return list(dataset[column])
    values = []
    for row, example in enumerate(dataset):
        if not isinstance(example, dict) or column not in example:
            present = sorted(example) if isinstance(example, dict) else type(example).__name__
            raise ValueError(f"Training example {row} has no {column!r} key ({setting}); it has {present}.")
        values.append(example[column])
    return values


class CurriculumTrainerMixin:
    """Adds a curriculum sampler to a TRL trainer that samples in ``RepeatSampler``'s layout (GRPO, RLOO)."""

    def __init__(self, *args, **kwargs):
        config = kwargs.get("args", args[2] if len(args) > 2 else None)  # (model, reward_funcs, args, ...)
        if getattr(config, "use_vllm", False) and getattr(config, "vllm_mode", None) == "colocate":
            from .vllm_cpu import keep_weights_reloadable

            keep_weights_reloadable()  # a CPU vLLM would otherwise refuse TRL's first weight sync (vllm_cpu.py)
        released = None
        if getattr(config, "curriculum_order", "step") == "released":
            args, kwargs, released = _with_released_list(config, args, kwargs)
        super().__init__(*args, **kwargs)
        warn_slow_cpu_bf16(self.args)
        # curriculum_order='released': the list that replaced the training set (TRL's own sampler draws from it)
        self.curriculum_list: ReleasedOrder | None = released
        self.curriculum_sampler: CurriculumSampler | None = None
        self.curriculum_tracker: RewardTracker | None = None
        self._curriculum_position: tuple[int, int] | None = None
        self._curriculum_chunk: ChunkDraw | None = None
        # What each optimizer step trained, exactly (TRL's logged metrics are averages over a logging window).
        self.curriculum_steps: dict[int, dict[str, float]] = {}
        self._baseline_difficulty: np.ndarray | None = None
        self._data_fingerprint: str | None = None
        if self.args.curriculum != "none" and released is None:
            self.curriculum_sampler = self._build_curriculum_sampler()
            for callback in self.callback_handler.callbacks:
                if hasattr(callback, "bind_curriculum_trainer"):
                    callback.bind_curriculum_trainer(self)
        else:
            self._baseline_difficulty = self._difficulty_for_logging()

    def _pass_rate_samples(self) -> int | None:
        """Samples behind the difficulty column when `trl-curriculum score --method pass-rate` tagged it."""
        column = self.args.difficulty_column
        return None if column is None else pass_rate_samples(self.train_dataset, column)

    @property
    def curriculum_difficulty_scale(self) -> str:
        """The scale the difficulty column is read on: the setting, else chosen by what the column is."""
        return resolve_scale(self.args.curriculum_difficulty_scale, self._pass_rate_samples() is not None)

    def _difficulty_for_logging(self) -> np.ndarray | None:
        """With TRL's own sampler (curriculum='none', or a released list), the difficulty column (when there is a
        valid one), so the run logs the same difficulty panels as a curriculum run; TRL's sampler is left as it
        is whatever the column holds."""
        columns = getattr(self.train_dataset, "column_names", None) or []
        if self.args.difficulty_column is None or self.args.difficulty_column not in columns:
            return None
        try:
            return validate_difficulties(
                self.train_dataset[self.args.difficulty_column],
                self.args.difficulty_column,
                self.curriculum_difficulty_scale,
            )
        except ValueError as error:
            logger.warning("curriculum='none': not logging difficulty (%s)", error)
            return None

    # -- the sampler --------------------------------------------------------------------------------------------
    def _curriculum_layout(self) -> ChunkLayout:
        return ChunkLayout(
            num_rows=len(self.train_dataset),
            prompts_per_chunk=self.args.generation_batch_size // self.num_generations,
            num_generations=self.num_generations,
            repeat_count=self.num_iterations * self.args.steps_per_generation,
            gradient_accumulation_steps=self.args.gradient_accumulation_steps,
        )

    def _difficulty_deferred(self) -> bool:
        """True when a DifficultyCallback will score the training set at train begin."""
        return any(getattr(cb, "scores_missing_difficulty", False) for cb in self.callback_handler.callbacks)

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
        columns = getattr(self.train_dataset, "column_names", None) or []
        column = args.difficulty_column
        if column is None:
            if args.curriculum in ("gaussian", "naive", "adaptive", "levelup") and not self._difficulty_deferred():
                raise ValueError(
                    f"curriculum={args.curriculum!r} draws by difficulty, but difficulty_column is none. Name the "
                    "column (e.g. one `trl-curriculum score` wrote), or add a DifficultyCallback to score one."
                )
            difficulty = None  # uniform ignores it; the model-aware curricula start from Jeffreys' prior
        elif column not in columns and self._difficulty_deferred():
            difficulty = None  # the DifficultyCallback scores it at train begin
        else:
            difficulty = read_column(self.train_dataset, column)  # a missing column is named, for every curriculum
        scale = self.curriculum_difficulty_scale
        samples = self._pass_rate_samples()
        if samples is not None and scale != "raw":
            logger.warning(
                "Column %r is a pass rate (scored by `trl-curriculum score --method pass-rate`) but is read on the "
                "%r scale: curriculum_difficulty_scale raw (the default for such a column) keeps what it means.",
                column,
                scale,
            )
        if args.curriculum in MODEL_AWARE and difficulty is not None and samples is None and scale != "raw":
            logger.warning(
                "curriculum=%r takes 1 - difficulty as each prompt's prior pass rate, but column %r is read on the "
                "%r scale, which spreads the values evenly over [0, 1] whatever they mean. If the column is a pass "
                "rate (e.g. 1 - mean reward), set curriculum_difficulty_scale raw.",
                args.curriculum,
                column,
                scale,
            )
        if args.curriculum_prior_strength is not None:
            prior_strength = args.curriculum_prior_strength
        else:
            prior_strength = float(samples) if samples is not None else 2.0
        online = args.curriculum == "adaptive" or args.curriculum_online_weight > 0
        if online:
            self.curriculum_tracker = RewardTracker(layout.num_rows, args.curriculum_reward_ema)
        kwargs = {
            "difficulty_scale": scale,
            "seed": args.data_seed if args.data_seed is not None else args.seed,
            "total_steps": lambda: self.state.max_steps,
            # After a multi-process mid-epoch resume set_epoch is never called: derive the epoch instead.
            "epoch_source": lambda: layout.epoch_of_step(self.state.global_step),
            "difficulty_column": column or "difficulty",
            "update_delay_steps": update_delay_steps(self.args),
            "tracker": self.curriculum_tracker,
            "online_weight": args.curriculum_online_weight,
        }
        if args.curriculum in ("gaussian", "adaptive"):
            kwargs.update(sigma=args.curriculum_sigma)
        if args.curriculum == "gaussian":
            kwargs.update(mu0=args.curriculum_mu0, schedule=args.curriculum_schedule, power=args.curriculum_power)
        if args.curriculum in MODEL_AWARE:
            kwargs["belief"] = PassRateBelief(
                layout.num_rows, prior_strength=prior_strength, **belief_settings(args, args.curriculum)
            )
        if args.curriculum == "learnability":
            kwargs["floor"] = args.curriculum_learnability_floor
            kwargs["sharpness"] = args.curriculum_learnability_sharpness
        if args.curriculum == "thompson":
            kwargs["target"] = args.curriculum_target_pass_rate
        if args.curriculum == "adaptive":
            kwargs["controller"] = AdaptiveMu(
                mu0=args.curriculum_mu0,
                eta=args.curriculum_eta,
                alpha=args.curriculum_alpha,
                target=args.normalised_target_reward,
            )
        if args.curriculum == "levelup":
            kwargs.update(self._level_up(layout, difficulty))
        return CURRICULUM_SAMPLERS[args.curriculum](layout, difficulty, **kwargs)

    def _level_up(self, layout: ChunkLayout, difficulty) -> dict:
        """The level-up rule and each row's task: levels are the distinct difficulty values of each task."""
        args = self.args
        if difficulty is None:
            raise ValueError(
                "curriculum='levelup' reads its levels from the difficulty column, which is not there yet."
            )
        task_column = args.curriculum_task_column
        if task_column is None:
            tasks = np.zeros(layout.num_rows, dtype=np.int64)
        else:
            tasks, _ = task_ids(read_column(self.train_dataset, task_column, "curriculum_task_column"))
        values = validate_difficulties(difficulty, args.difficulty_column or "difficulty", "rank")
        _, levels = level_of_rows(values, tasks)
        per_step = args.per_device_train_batch_size * args.gradient_accumulation_steps * self.accelerator.num_processes
        rule = LevelUpRule(
            levels,
            window=args.curriculum_levelup_window_steps * per_step,
            interval_steps=args.curriculum_levelup_interval_steps,
            success=args.curriculum_levelup_success,
            failure=args.curriculum_levelup_failure,
        )
        return {"rule": rule, "tasks": tasks}

    def _get_train_sampler(self, dataset=None):
        if self.curriculum_sampler is None:
            sampler = super()._get_train_sampler(dataset)
            if getattr(sampler, "shuffle", False) and isinstance(getattr(sampler, "generator", None), torch.Generator):
                for _ in range(getattr(self, "_epochs_to_replay", 0)):  # one permutation per epoch trained
                    torch.randperm(sampler.num_samples, generator=sampler.generator)
            return sampler
        rows = len(self.train_dataset)
        if rows != self.curriculum_sampler.layout.num_rows:
            raise ValueError(
                f"The training dataset changed size after the trainer was built ({rows} rows, the curriculum was "
                f"built for {self.curriculum_sampler.layout.num_rows}). Build a new trainer for a new dataset."
            )
        return self.curriculum_sampler

    # -- which chunk is training --------------------------------------------------------------------------------
    def train(self, resume_from_checkpoint=None, *args, **kwargs):
        self._curriculum_position = None  # re-derived from the (possibly resumed) global step at the first batch
        self._epochs_to_replay = self._epochs_trained_at(resume_from_checkpoint)
        return super().train(resume_from_checkpoint, *args, **kwargs)

    def _epochs_trained_at(self, checkpoint) -> int:
        """Whole epochs a resumed run has trained (its checkpoint's ``epoch``), for TRL's own sampler to replay;
        0 for a fresh run, a curriculum sampler (it resumes its own stream) or ``ignore_data_skip``."""
        if self.curriculum_sampler is not None or self.args.ignore_data_skip or not checkpoint:
            return 0
        if checkpoint is True:
            checkpoint = get_last_checkpoint(self.args.output_dir)
            if checkpoint is None:
                return 0  # transformers names the missing checkpoint
        try:
            epoch = json.loads((Path(checkpoint) / "trainer_state.json").read_text())["epoch"]
        except (OSError, ValueError, KeyError, TypeError):
            return 0  # transformers refuses or names what it cannot load
        return int(math.floor(float(epoch) + 1e-9)) if isinstance(epoch, (int, float)) else 0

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
        if self.model.training:
            if self.curriculum_sampler is not None:
                self._curriculum_chunk = self._current_chunk()
                draw = self._curriculum_chunk
                self._log_curriculum(
                    draw.step, draw.mu, draw.difficulty, draw.pass_rate, draw.pass_rate_std, draw.level
                )
            elif self._baseline_difficulty is not None:
                self._log_baseline_difficulty(generation_batch)
        return super()._prepare_inputs(generation_batch)

    def _log_baseline_difficulty(self, rows) -> None:
        """curriculum='none': the difficulty of this rank's rows of the batch, on the curriculum's [0, 1] axis."""
        column = self.args.difficulty_column
        if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) and column in r for r in rows):
            return
        values = scale_like_column(
            [r[column] for r in rows], self._baseline_difficulty, self.curriculum_difficulty_scale
        )
        step = self.state.global_step
        self._log_curriculum(step, None, values)

    # -- what training observes ---------------------------------------------------------------------------------
    def _calculate_rewards(self, inputs, prompts, completions, completion_ids_list):
        rewards_per_func = super()._calculate_rewards(inputs, prompts, completions, completion_ids_list)
        learns = self.curriculum_tracker is not None or any(
            hasattr(self.curriculum_sampler, name) for name in ("belief", "rule")
        )
        if learns and self.model.training and self._curriculum_chunk is not None:
            self._observe(rewards_per_func)
        return rewards_per_func

    def _observe(self, rewards_per_func: torch.Tensor) -> None:
        """Per-prompt mean reward of the chunk being generated -> reward tracker (and the adaptive mean)."""
        chunk = self._curriculum_chunk
        rewards = rewards_per_func.detach().float().cpu()
        weights = self.reward_weights.detach().float().cpu()
        unscorable = torch.isnan(rewards).all(dim=1)
        total = (rewards * weights).nansum(dim=1)
        total[unscorable] = float("nan")
        raw = total.numpy().reshape(-1, self.num_generations)
        raw = np.where(np.isfinite(raw), raw, np.nan)  # +-inf: not scored, as the scorer reads it (never a success)
        groups = normalise_rewards(raw, self.args.curriculum_reward_range)
        if groups.shape[0] != len(chunk.indices):
            raise RuntimeError(
                f"Got rewards for {groups.shape[0]} prompt groups while the curriculum's chunk holds "
                f"{len(chunk.indices)} "
                "prompts: the trainer's batches no longer follow the sampler's layout."
            )
        scored = np.isfinite(groups)
        counts = scored.sum(axis=1)
        group_means = np.where(counts > 0, np.where(scored, groups, 0.0).sum(axis=1) / np.maximum(counts, 1), np.nan)
        sampler = self.curriculum_sampler
        sampler.check_not_drawn(chunk.step + sampler.update_delay_steps, f"The rewards observed at step {chunk.step}")
        key = sampler.layout.global_chunk(chunk.epoch, chunk.chunk)
        tracker, belief = self.curriculum_tracker, getattr(sampler, "belief", None)
        # False for both when a resumed run regenerates its first chunk: observed before the checkpoint
        fresh = tracker is not None and tracker.observe(chunk.step, key, chunk.indices, group_means)
        if belief is not None:
            successes, trials = belief.outcomes(groups, raw)
            fresh = belief.observe(chunk.step, key, chunk.indices, successes, trials) or fresh
        rule = getattr(sampler, "rule", None)
        if rule is not None:
            fresh = rule.observe(chunk.step, key, sampler.tasks[chunk.indices], groups) or fresh
        if not fresh:
            return
        controller = getattr(sampler, "controller", None)
        if controller is not None:
            finite = group_means[np.isfinite(group_means)]
            controller.observe(chunk.step, float(finite.mean()) if finite.size else float("nan"))
        completed = self.state.global_step
        for state in (tracker, belief):
            if state is not None:
                state.fold(completed - sampler.update_delay_steps)
        sampler.timeline.prune(completed)

    def _log_curriculum(
        self,
        step: int,
        mu: float | None,
        difficulty: np.ndarray | None,
        pass_rate: np.ndarray | None = None,
        pass_rate_std: np.ndarray | None = None,
        level: np.ndarray | None = None,
    ) -> None:
        # One entry per micro-batch: TRL averages a logging window's entries, which weights each chunk by the
        # micro-steps it trains, and every logged step carries the keys even when it generates nothing. The
        # exact per-step values go to ``curriculum_steps`` (first micro-batch of the step) for reports.
        metrics = self._metrics["train"]
        record = {}
        if mu is not None:
            metrics["curriculum/mu"].append(mu)
            record["mu"] = float(mu)
        if difficulty is not None:
            record["difficulty_mean"] = float(np.mean(difficulty))
            record["difficulty_std"] = float(np.std(difficulty))
            metrics["curriculum/difficulty_mean"].append(record["difficulty_mean"])
            metrics["curriculum/difficulty_std"].append(record["difficulty_std"])
        if pass_rate is not None:  # the posterior's mean and spread over the prompts trained at the step
            record["pass_rate_mean"] = float(np.mean(pass_rate))
            record["pass_rate_std"] = float(np.mean(pass_rate_std))
            metrics["curriculum/pass_rate_mean"].append(record["pass_rate_mean"])
            metrics["curriculum/pass_rate_std"].append(record["pass_rate_std"])
        if level is not None:  # the level-up curriculum: the current level of the trained prompts' tasks
            record["level_mean"] = float(np.mean(level))
            metrics["curriculum/level_mean"].append(record["level_mean"])
        if record:
            self.curriculum_steps.setdefault(int(step), record)

    # -- checkpoints --------------------------------------------------------------------------------------------
    def _save_rng_state(self, output_dir):
        # transformers saves a checkpoint's model, optimizer and RNG state, then trainer_state.json, then rotates
        # old checkpoints away: the curriculum's state goes in here, before the folder looks complete and before
        # the rotation can delete the last good checkpoint
        super()._save_rng_state(output_dir)
        self._save_curriculum_state(output_dir)

    def _save_checkpoint(self, model, trial):
        super()._save_checkpoint(model, trial)
        folder = os.path.join(self._get_output_dir(trial=trial), f"{PREFIX_CHECKPOINT_DIR}-{self.state.global_step}")
        if not os.path.exists(os.path.join(folder, CURRICULUM_STATE_NAME)):  # save_only_model: no RNG state saved
            self._save_curriculum_state(folder)

    def _save_curriculum_state(self, folder) -> None:
        """The curriculum's state in ``folder``, each file written whole (beside it, fsynced, renamed): the arrays
        first, then the metadata, whose presence says the state is complete. A released list stores what made it
        (it is rebuilt from the data and the settings, and a resume checks it is the same list)."""
        if not self.args.should_save:
            return
        if self.curriculum_list is not None:
            meta = {"strategy": self.args.curriculum, "released_list": self.curriculum_list.state_dict()}
            write_atomic(os.path.join(folder, CURRICULUM_STATE_NAME), json.dumps(meta, indent=2))
            return
        if self.curriculum_sampler is None:
            return
        meta, arrays = self.curriculum_sampler.state_dict()
        meta["trainer"] = self._curriculum_job()
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        write_atomic(os.path.join(folder, CURRICULUM_ARRAYS_NAME), buffer.getvalue())
        write_atomic(os.path.join(folder, CURRICULUM_STATE_NAME), json.dumps(meta, indent=2))

    def _load_from_checkpoint(self, resume_from_checkpoint, model=None):
        # a model whose weights transformers renames on save (Qwen2.5-VL) would otherwise resume with none of the
        # checkpoint's weights (checkpoint_weights.py); sharded engines load their own checkpoints
        target = self.accelerator.unwrap_model(model if model is not None else self.model)
        sharded = self.is_deepspeed_enabled or self.is_fsdp_enabled
        if not sharded and load_renamed_weights(target, resume_from_checkpoint):
            return
        super()._load_from_checkpoint(resume_from_checkpoint, model)

    def _load_optimizer_and_scheduler(self, checkpoint):
        super()._load_optimizer_and_scheduler(checkpoint)
        if checkpoint is None:
            return
        path = os.path.join(checkpoint, CURRICULUM_STATE_NAME)
        saved = _read_state_json(path) if os.path.exists(path) else None
        if (saved is not None and "released_list" in saved) or self.curriculum_list is not None:
            self._check_released_resume(checkpoint, saved)
            return
        if self.curriculum_sampler is None:
            if saved is not None:
                strategy = saved.get("strategy")
                raise ValueError(
                    f"{checkpoint} was written by a curriculum={strategy!r} run, but this run has curriculum='none': "
                    f"resuming would silently train on TRL's sampler instead. Resume with --curriculum {strategy}."
                )
            return
        if not os.path.exists(path):
            raise FileNotFoundError(
                f"{path} is missing: this checkpoint was not written by a curriculum={self.args.curriculum!r} run, "
                "so resuming cannot continue its curriculum."
            )
        meta, arrays = read_curriculum_state(checkpoint)
        try:
            self.curriculum_sampler.load_state_dict(meta, arrays, completed_steps=self.state.global_step)
            job = meta.get("trainer", {})
            for key, mine in self._curriculum_job().items():
                if key not in job:
                    raise ValueError(
                        f"field 'trainer.{key}' is missing: the checkpoint does not say which {key} it ran with, so "
                        "resuming cannot check that it continues the same curriculum."
                    )
                if job[key] != mine:
                    raise ValueError(
                        f"The checkpoint's curriculum state has {key}={job[key]!r} but this run has {mine!r}: "
                        "resuming would not continue the same curriculum. Resume with the original settings."
                    )
        except (KeyError, TypeError) as error:  # a field of the wrong shape the readers did not foresee
            raise ValueError(
                f"{checkpoint}: the curriculum state is damaged ({type(error).__name__}: {error})."
            ) from None
        except ValueError as error:
            raise ValueError(f"{checkpoint} ({CURRICULUM_STATE_NAME} / {CURRICULUM_ARRAYS_NAME}): {error}") from None

    def _check_released_resume(self, checkpoint, saved: dict | None) -> None:
        """A checkpoint of a released-list run resumes only a run on the same list, and only such a run."""
        path = os.path.join(checkpoint, CURRICULUM_STATE_NAME)
        if self.curriculum_list is None:
            raise ValueError(
                f"{path} was written by a curriculum_order='released' run, but this run has curriculum_order="
                f"{self.args.curriculum_order!r}: resuming would change how prompts are chosen. Resume with "
                "--curriculum_order released."
            )
        if saved is None or not isinstance(saved.get("released_list"), dict):
            raise ValueError(
                f"{path} holds no released list (this checkpoint was not written by a curriculum_order='released' "
                "run, or its state is missing): resuming cannot check it trains on the same list."
            )
        try:
            self.curriculum_list.check_resume(saved["released_list"])
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None

    def _curriculum_job(self) -> dict:
        """What the trainer adds to the curriculum's settings: how rewards become observations, and which rows
        the curriculum's state is about (a content fingerprint of the prompts and the difficulty column: the
        same number of rows in another order, or with another column, would put the state on other prompts)."""
        return {
            "reward_range": [float(v) for v in self.args.curriculum_reward_range],
            "reward_weights": [float(w) for w in self.reward_weights.tolist()],
            "data_fingerprint": self._curriculum_data_fingerprint(),
        }

    def _curriculum_data_fingerprint(self) -> str:
        if self._data_fingerprint is None:
            column = self.args.difficulty_column
            self._data_fingerprint = rows_fingerprint(
                self.train_dataset, ("prompt", column) if column else ("prompt",)
            )
        return self._data_fingerprint


def _read_state_json(path) -> dict:
    try:
        with open(path, encoding="utf-8") as f:
            meta = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} cannot be read ({error}): the checkpoint is damaged; resume from another.") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path} must hold a JSON object, got {type(meta).__name__}.")
    return meta


def read_curriculum_state(checkpoint) -> tuple[dict, dict[str, np.ndarray]]:
    """``(metadata, arrays)`` of a checkpoint's curriculum state; a torn or unreadable file is named."""
    meta = _read_state_json(os.path.join(checkpoint, CURRICULUM_STATE_NAME))
    arrays_path = os.path.join(checkpoint, CURRICULUM_ARRAYS_NAME)
    try:
        with np.load(arrays_path) as stored:
            arrays = {name: stored[name] for name in stored.files}
    except FileNotFoundError:
        raise FileNotFoundError(
            f"{arrays_path} is missing: the checkpoint is incomplete; resume from another."
        ) from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(
            f"{arrays_path} cannot be read ({error}): the checkpoint is damaged; resume from another."
        ) from None
    return meta, arrays


class CurriculumGRPOTrainer(CurriculumTrainerMixin, GRPOTrainer):
    """[`~trl.GRPOTrainer`] whose prompts follow the curriculum of a [`CurriculumGRPOConfig`].

    Swap it for `GRPOTrainer` (and `CurriculumGRPOConfig` for `GRPOConfig`) and pass `--curriculum gaussian`.
    """


class CurriculumRLOOTrainer(CurriculumTrainerMixin, RLOOTrainer):
    """[`~trl.RLOOTrainer`] whose prompts follow the curriculum of a [`CurriculumRLOOConfig`]."""
