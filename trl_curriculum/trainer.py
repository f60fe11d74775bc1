"""CurriculumGRPOConfig / CurriculumGRPOTrainer (and the RLOO pair): TRL's trainers with a curriculum sampler.

The only parent behaviour replaced is the choice of training sampler (``_get_train_sampler``); everything else
is TRL's, with three small additions around it:

- ``_prepare_inputs`` notes which chunk of the stream each micro-batch belongs to, so the curriculum's numbers
  (``curriculum/mu``, the mean and std of the difficulty trained at the step) go into TRL's own metrics and
  reach every ``report_to`` backend;
- ``_calculate_rewards`` hands the rewards TRL has already gathered across ranks to the curriculum (reward
  tracker, adaptive mean) when the curriculum learns online; every rank sees the same numbers, so the state
  stays identical without extra communication;
- ``_save_checkpoint`` / ``_load_optimizer_and_scheduler`` store and restore the curriculum's state beside the
  trainer state (the same place TRL keeps its adaptive-entropy state), so a resume needs nothing else;
- ``__init__`` validates the difficulty column and the settings, so bad input fails before the first step.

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
from dataclasses import dataclass, field, fields
from numbers import Real
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from torch.utils.data import IterableDataset
from transformers.trainer_utils import PREFIX_CHECKPOINT_DIR, get_last_checkpoint
from trl import GRPOConfig, GRPOTrainer, RLOOConfig, RLOOTrainer

from .adaptive import AdaptiveMu
from .belief import PassRateBelief
from .checkpoint_weights import load_renamed_weights
from .files import write_atomic
from .fingerprint import rows_fingerprint
from .layout import ChunkLayout
from .level_up import LevelUpRule, LevelUpSampler, level_of_rows, task_ids
from .model_aware import LearnabilitySampler, ThompsonSampler
from .online import RewardTracker, normalise_rewards
from .precision import warn_slow_cpu_bf16
from .released_order import CURRICULUM_ORDERS, RELEASED_ORDER_CURRICULA, ReleasedOrder
from .samplers import SAMPLERS, ChunkDraw, CurriculumSampler
from .scales import (
    DIFFICULTY_SCALES,
    pass_rate_samples,
    resolve_scale,
    scale_difficulties,
    scale_like_column,
    validate_difficulties,
)
from .schedules import SCHEDULES

logger = logging.getLogger(__name__)

CURRICULA = ("none", "uniform", "naive", "gaussian", "adaptive", "learnability", "thompson", "levelup")
MODEL_AWARE = ("learnability", "thompson")
# The config fields each curriculum reads (beyond TRL's): what decides its stream, e.g. for a benchmark's bookkeeping.
_COLUMN = ("difficulty_column", "curriculum_difficulty_scale", "curriculum_update_delay_steps")
_ONLINE = ("curriculum_online_weight", "curriculum_reward_ema", "curriculum_reward_range")
_GAUSSIAN = ("curriculum_mu0", "curriculum_sigma")
_BELIEF = (
    "curriculum_prior_strength",
    "curriculum_half_life_steps",
    "curriculum_column_half_life_steps",
    "curriculum_posterior_decay",
    "curriculum_peer_strength",
    "curriculum_peer_bandwidth",
    "curriculum_success_threshold",
    "curriculum_reward_range",
)
CURRICULUM_SETTINGS = {
    "none": (),
    "uniform": _ONLINE + ("curriculum_order",),
    "naive": _COLUMN + _ONLINE + ("curriculum_order",),
    "gaussian": _COLUMN
    + _ONLINE
    + _GAUSSIAN
    + ("curriculum_schedule", "curriculum_power", "curriculum_order", "curriculum_list_steps"),
    "adaptive": _COLUMN
    + _ONLINE
    + _GAUSSIAN
    + ("curriculum_eta", "curriculum_alpha", "curriculum_target_reward", "curriculum_reward_range"),
    "learnability": _COLUMN
    + _ONLINE
    + _BELIEF
    + ("curriculum_learnability_floor", "curriculum_learnability_sharpness"),
    "thompson": _COLUMN + _ONLINE + _BELIEF + ("curriculum_target_pass_rate",),
    "levelup": _COLUMN
    + _ONLINE
    + (
        "curriculum_task_column",
        "curriculum_levelup_success",
        "curriculum_levelup_failure",
        "curriculum_levelup_window_steps",
        "curriculum_levelup_interval_steps",
        "curriculum_reward_range",
    ),
}
# curriculum_peer_strength None: pooling helped Thompson's selection and not learnability's (selection_simulation.py)
PEER_STRENGTH_DEFAULTS = {"thompson": 8.0, "learnability": 0.0}
CURRICULUM_SAMPLERS = {
    **SAMPLERS,
    LearnabilitySampler.strategy: LearnabilitySampler,
    ThompsonSampler.strategy: ThompsonSampler,
    LevelUpSampler.strategy: LevelUpSampler,
}
# the released list is one row index per entry: 10^7 list steps is 20 million rows of 2 prompts (160 MB)
MAX_LIST_STEPS = 10_000_000
CURRICULUM_STATE_NAME = "curriculum_state.json"
CURRICULUM_ARRAYS_NAME = "curriculum_state.npz"


def _check_float(name: str, value, requirement: str = "", ok=lambda v: True) -> None:
    """Refuse a setting that is not a finite real number (numpy's included) meeting ``requirement``, naming both."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value) or not ok(value):
        raise ValueError(f"{name} must be a finite number{' ' + requirement if requirement else ''}, got {value!r}.")


@dataclass
class CurriculumArguments:
    """Curriculum settings shared by every curriculum trainer config.

    Args:
        curriculum (`str`, *optional*, defaults to `"none"`):
            How each step's prompts are chosen: `"gaussian"` (SA-GCS), `"adaptive"` (the same Gaussian, its mean
            driven by the observed reward), `"learnability"` (P proportional to s^k + floor, s the chance under each
            prompt's pass-rate belief that its next group has reward spread), `"thompson"` (per chunk, the prompts
            whose Thompson-sampled pass rate lies nearest `curriculum_target_pass_rate`), `"levelup"`
            (reasoning-gym's coaching rule: each task's level goes up when its recent accuracy reaches a threshold,
            the rows at or below it drawn uniformly), `"naive"` (ranked easy to hard over the run), `"uniform"`
            (random chunks, the paper's Random baseline) or `"none"` (TRL's own sampler).
        difficulty_column (`str` or `None`, *optional*, defaults to `"difficulty"`):
            Dataset column with one difficulty per row (higher is harder). Read from the training dataset even when
            `remove_unused_columns=True` strips it from the batches. A named column that is missing is an error
            for every curriculum; `None` (or `"none"`) says there is none: `uniform` then ignores difficulty and
            the model-aware curricula start from an uninformative prior.
        curriculum_mu0 (`float`, *optional*, defaults to `0.0`):
            Gaussian mean at the first step, on the [0, 1] difficulty scale.
        curriculum_sigma (`float`, *optional*, defaults to `0.3`):
            Gaussian standard deviation on the [0, 1] difficulty scale; must be > 0.
        curriculum_schedule (`str`, *optional*, defaults to `"linear"`):
            How mu moves from `curriculum_mu0` to 1: `"linear"` (the paper), `"cosine"` or `"power"`.
        curriculum_power (`float`, *optional*, defaults to `0.5`):
            Exponent p of the `"power"` schedule, mu = mu0 + (1 - mu0) (t / (T - 1))^p.
        curriculum_order (`str`, *optional*, defaults to `"step"`):
            `"step"`: the sampler draws each step's prompts as the run goes (what the paper describes). `"released"`:
            as the paper's released code ran it (`released_order.py`), a list of rows written before training
            (`gaussian`: `curriculum_list_steps` x the prompts of a step, drawn with replacement at mean
            `mu0 + (1 - mu0)(i + 1)/T`; `naive`: every row ranked easy to hard; `uniform`: every row) that becomes
            the training set, which TRL's own sampler then shuffles (`shuffle_dataset`, `seed`).
        curriculum_list_steps (`int` or `None`, *optional*, defaults to `None`):
            `curriculum_order="released"`, `gaussian`: the list's steps T (the released script's 2,000); `None`:
            `max_steps`.
        curriculum_difficulty_scale (`str` or `None`, *optional*, defaults to `None`):
            How difficulties are put on [0, 1]: `"rank"` (quantiles), `"minmax"`, or `"raw"` (as given, must lie in
            [0, 1]: the paper literally). `None`: `"raw"` for a column `trl-curriculum score --method pass-rate`
            wrote (it is tagged as a pass rate in the dataset's features), `"rank"` for any other.
        curriculum_update_delay_steps (`int` or `None`, *optional*, defaults to `None`):
            Steps between a change of the curriculum's state (an observed reward, a re-scored difficulty) and the
            first draw it affects; it must cover the dataloader's prefetch (checked at run time). `None`:
            `1 + ceil((1 + dataloader_num_workers * prefetch_factor) / gradient_accumulation_steps)`, 2 by default.
        curriculum_reward_range (`list[float]`, *optional*, defaults to `[0.0, 1.0]`):
            `[low, high]` of the weighted total reward; rewards are normalised to [0, 1] with it for the reward
            tracker and the adaptive mean (CityNav's composite reward: `[0, 3]`).
        curriculum_target_reward (`float` or `None`, *optional*, defaults to `None`):
            Adaptive only: the total reward (in reward units, inside the range) the mean aims for; `None`: the
            middle of `curriculum_reward_range`.
        curriculum_eta (`float`, *optional*, defaults to `0.05`):
            Adaptive only: the largest move of mu per observation (> 0), on the [0, 1] axis.
        curriculum_alpha (`float`, *optional*, defaults to `2.0`):
            Adaptive only: sensitivity, mu += eta * tanh(alpha * (reward - target)) (normalised reward).
        curriculum_reward_ema (`float`, *optional*, defaults to `0.3`):
            Weight of a prompt's newest group reward in its EMA, in (0, 1].
        curriculum_prior_strength (`float` or `None`, *optional*, defaults to `None`):
            Learnability/Thompson: pseudo-observations n0 the column is worth at step 0 in each prompt's belief
            (n0 observations at p0 = 1 - difficulty on the [0, 1] axis, on top of Jeffreys' Beta(1/2, 1/2)), in
            [0, 1e6]; they fade with the steps like any evidence. `None`: the samples behind a tagged pass-rate
            column (it counts as the observations it was estimated from), else 2. Without a column, or with a
            constant one, there are none.
        curriculum_half_life_steps (`float` or `None`, *optional*, defaults to `64.0`):
            Learnability/Thompson: optimizer steps after which an observed group (a prompt's own, its peers')
            counts half, whether or not its prompt is drawn again: the model moves. Nothing older than 6
            half-lives counts. `None`: what training observes never fades with the steps.
        curriculum_column_half_life_steps (`float` or `None`, *optional*, defaults to `8.0`):
            Learnability/Thompson: the same for the column's pseudo-observations, which describe the model at step
            0: a column scored on the starting model goes stale within the first steps, when the model learns how
            to answer at all, so it fades faster than what training observes (measured:
            `benchmarks/selection_simulation.py`). `None`: the column never fades.
        curriculum_posterior_decay (`float`, *optional*, defaults to `0.5`):
            Learnability/Thompson: a prompt's earlier outcomes are also multiplied by this each time it is
            observed again (MoPPS's per-visit forgetting), in (0, 1]; 1: only the fading in steps. 0.5 selected better
            than 1 (the earlier default) in every simulated pool where the model moves, and halved the re-picks
            of prompts whose last group was all correct (`benchmarks/selection_simulation.py`).
        curriculum_peer_strength (`float` or `None`, *optional*, defaults to `None`):
            Learnability/Thompson: the most observations a prompt's peers (the other prompts of its column level
            and, by `curriculum_peer_bandwidth`, the neighbouring levels; every prompt without a column) are worth
            in its belief, as much as their pass rates agree: when training shows a level learnt, the level's
            prompts not drawn since move with it. >= 0; 0: no pooling. `None`: 8 for thompson, 0 for learnability
            (pooling helped Thompson's selection when the model moves and did not help learnability's:
            `benchmarks/selection_simulation.py`).
        curriculum_peer_bandwidth (`float`, *optional*, defaults to `0.05`):
            Learnability/Thompson: width (on the column's [0, 1] axis) of the Gaussian kernel that weighs
            neighbouring column levels' evidence in a prompt's peers; 0: its own level only.
        curriculum_success_threshold (`float` or `None`, *optional*, defaults to `None`):
            Learnability/Thompson: total reward (reward units) at or above which a completion counts as solved,
            in (low, high] of `curriculum_reward_range`.
            `None` (default): each completion's reward normalised by `curriculum_reward_range` is a fractional
            success, which needs no threshold and is exactly pass/fail for a binary reward.
        curriculum_learnability_floor (`float`, *optional*, defaults to `0.01`):
            Learnability: the floor eps of P proportional to s^k + eps (> 0), so no prompt is starved.
        curriculum_learnability_sharpness (`float`, *optional*, defaults to `6.0`):
            Learnability: the exponent k of P proportional to s^k + eps, s the probability under the belief that the
            prompt's next group has reward spread (> 0).
        curriculum_target_pass_rate (`float`, *optional*, defaults to `0.5`):
            Thompson: the pass rate the chosen prompts' sampled theta lies nearest, in (0, 1).
        curriculum_task_column (`str` or `None`, *optional*, defaults to `None`):
            Levelup: the column naming each row's task (levels and accuracy are per task); `None`: one task.
        curriculum_levelup_success (`float`, *optional*, defaults to `0.7`):
            Levelup: mean normalised reward of a task's recent completions at or above which it goes up a level
            (reasoning-gym's `success_threshold`).
        curriculum_levelup_failure (`float`, *optional*, defaults to `0.1`):
            Levelup: at or below which it goes down one (reasoning-gym's `failure_threshold`).
        curriculum_levelup_window_steps (`int`, *optional*, defaults to `20`):
            Levelup: the accuracy is over a task's last completions, as many as this many steps generate
            (reasoning-gym's `last_k` = generations x batch x 20 steps).
        curriculum_levelup_interval_steps (`int`, *optional*, defaults to `30`):
            Levelup: steps between checks of the rule (reasoning-gym's `update_steps`).
        curriculum_online_weight (`float`, *optional*, defaults to `0.0`):
            Weight of the online difficulty (1 - reward EMA) blended into the static difficulty for prompts seen
            so far; 0 keeps the static difficulty.
    """

    curriculum: str = field(
        default="none",
        metadata={
            "help": "How each step's prompts are chosen: 'gaussian' (SA-GCS), 'adaptive' (Gaussian whose mean follows "
            "the observed reward), 'learnability' (P ~ the chance of reward spread under each prompt's pass-rate "
            "belief), 'thompson' (Thompson-sampled pass rates nearest a target), 'naive' (ranked easy to hard), "
            "'uniform' (random "
            "chunks) or 'none' (TRL's sampler).",
            "choices": list(CURRICULA),
        },
    )
    difficulty_column: str | None = field(
        default="difficulty",
        metadata={
            "help": "Dataset column with one difficulty per row (higher is harder); 'none' if there is none "
            "(a named column that is missing is an error)."
        },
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
    curriculum_order: str = field(
        default="step",
        metadata={
            "help": "'step': each step's prompts drawn as the run goes; 'released': as the released code, a list of "
            "rows written before training (uniform, naive, gaussian) that TRL's own sampler shuffles.",
            "choices": list(CURRICULUM_ORDERS),
        },
    )
    curriculum_list_steps: int | None = field(
        default=None,
        metadata={
            "help": "curriculum_order='released', gaussian: the list's steps T (released: 2000); None: max_steps."
        },
    )
    curriculum_difficulty_scale: str | None = field(
        default=None,
        metadata={
            "help": "How difficulties are put on [0, 1]: 'rank' (quantiles), 'minmax', or 'raw' (as given). "
            "Default: 'raw' for a column `trl-curriculum score --method pass-rate` wrote, else 'rank'.",
            "choices": list(DIFFICULTY_SCALES),
        },
    )

    curriculum_update_delay_steps: int | None = field(
        default=None,
        metadata={
            "help": "Steps between a curriculum state change and the first draw it affects (covers prefetch). "
            "None: derived from the dataloader settings."
        },
    )
    curriculum_reward_range: list[float] = field(
        default_factory=lambda: [0.0, 1.0],
        metadata={"help": "[low, high] of the weighted total reward, to normalise it to [0, 1].", "nargs": 2},
    )
    curriculum_target_reward: float | None = field(
        default=None,
        metadata={"help": "Adaptive: total reward the mean aims for (reward units); None = middle of the range."},
    )
    curriculum_eta: float = field(
        default=0.05, metadata={"help": "Adaptive: largest move of mu per observation (> 0)."}
    )
    curriculum_alpha: float = field(default=2.0, metadata={"help": "Adaptive: tanh sensitivity (> 0)."})
    curriculum_reward_ema: float = field(
        default=0.3, metadata={"help": "Weight of a prompt's newest group reward in its EMA, in (0, 1]."}
    )
    curriculum_prior_strength: float | None = field(
        default=None,
        metadata={
            "help": "Learnability/Thompson: pseudo-observations behind the prior p0 = 1 - difficulty, in [0, 1e6]. "
            "Default: the samples behind a pass-rate column, else 2."
        },
    )
    curriculum_half_life_steps: float | None = field(
        default=64.0,
        metadata={
            "help": "Learnability/Thompson: optimizer steps after which an observed group counts half; None: "
            "what training observes never fades."
        },
    )
    curriculum_column_half_life_steps: float | None = field(
        default=8.0,
        metadata={
            "help": "Learnability/Thompson: optimizer steps after which the column's pseudo-observations (about "
            "step 0) count half; None: the column never fades."
        },
    )
    curriculum_posterior_decay: float = field(
        default=0.5,
        metadata={"help": "Learnability/Thompson: weight of a prompt's earlier outcomes when it is observed again."},
    )
    curriculum_peer_strength: float | None = field(
        default=None,
        metadata={
            "help": "Learnability/Thompson: the most observations a prompt's peers are worth (0: no pooling); "
            "None: 8 for thompson, 0 for learnability."
        },
    )
    curriculum_peer_bandwidth: float = field(
        default=0.05,
        metadata={
            "help": "Learnability/Thompson: kernel width over the column's [0, 1] axis for peers (0: own level)."
        },
    )
    curriculum_success_threshold: float | None = field(
        default=None,
        metadata={
            "help": "Learnability/Thompson: total reward at or above which a completion counts as solved; "
            "None: the normalised reward is a fractional success."
        },
    )
    curriculum_learnability_floor: float = field(
        default=0.01, metadata={"help": "Learnability: weight floor added to s^k, so no prompt is starved."}
    )
    curriculum_learnability_sharpness: float = field(
        default=6.0,
        metadata={
            "help": "Learnability: exponent k of the weight s^k, s = P(the prompt's next group has reward spread)."
        },
    )
    curriculum_target_pass_rate: float = field(
        default=0.5, metadata={"help": "Thompson: the sampled pass rate the chosen prompts lie nearest, in (0, 1)."}
    )
    curriculum_task_column: str | None = field(
        default=None,
        metadata={"help": "Levelup: the column naming each row's task; None: one task."},
    )
    curriculum_levelup_success: float = field(
        default=0.7, metadata={"help": "Levelup: recent mean reward at or above which a task goes up a level."}
    )
    curriculum_levelup_failure: float = field(
        default=0.1, metadata={"help": "Levelup: recent mean reward at or below which a task goes down a level."}
    )
    curriculum_levelup_window_steps: int = field(
        default=20, metadata={"help": "Levelup: the accuracy window, in steps' worth of completions."}
    )
    curriculum_levelup_interval_steps: int = field(
        default=30, metadata={"help": "Levelup: steps between checks of the rule."}
    )
    curriculum_online_weight: float = field(
        default=0.0,
        metadata={"help": "Weight of the online difficulty (1 - reward EMA) blended into the static one; 0 = off."},
    )

    def __post_init__(self):
        for setting in fields(CurriculumArguments):  # numpy numbers as Python's: checked alike, saved as JSON
            value = getattr(self, setting.name)
            if isinstance(value, np.generic):
                setattr(self, setting.name, value.item())
            elif isinstance(value, list | tuple) and any(isinstance(v, np.generic) for v in value):
                setattr(self, setting.name, [v.item() if isinstance(v, np.generic) else v for v in value])
        if isinstance(self.difficulty_column, str) and self.difficulty_column.strip().lower() in ("", "none"):
            self.difficulty_column = None
        if self.curriculum not in CURRICULA:
            raise ValueError(f"curriculum must be one of {CURRICULA}, got {self.curriculum!r}.")
        if self.curriculum_schedule not in SCHEDULES:
            raise ValueError(f"curriculum_schedule must be one of {SCHEDULES}, got {self.curriculum_schedule!r}.")
        if self.curriculum_difficulty_scale is not None and self.curriculum_difficulty_scale not in DIFFICULTY_SCALES:
            raise ValueError(
                f"curriculum_difficulty_scale must be one of {DIFFICULTY_SCALES}, "
                f"got {self.curriculum_difficulty_scale!r}."
            )
        # Every float setting is checked for NaN and inf as well as for its range: a NaN or an infinite
        # setting would otherwise surface many steps later as an empty draw or a NaN mean.
        _check_float("curriculum_sigma", self.curriculum_sigma, "> 0", lambda v: v > 0)
        _check_float("curriculum_mu0", self.curriculum_mu0, "in [0, 1]", lambda v: 0.0 <= v <= 1.0)
        _check_float("curriculum_power", self.curriculum_power, "> 0", lambda v: v > 0)
        if not isinstance(self.curriculum_reward_range, (list, tuple)):
            raise ValueError(
                f"curriculum_reward_range must be [low, high] (a list of two numbers), got "
                f"{self.curriculum_reward_range!r}."
            )
        reward_range = list(self.curriculum_reward_range)
        if (
            len(reward_range) != 2
            or not all(isinstance(v, Real) and not isinstance(v, bool) and math.isfinite(v) for v in reward_range)
            or not reward_range[0] < reward_range[1]
            or not math.isfinite(reward_range[1] - reward_range[0])
        ):
            raise ValueError(
                f"curriculum_reward_range must be [low, high] of finite numbers with low < high (and a finite "
                f"width), got {reward_range}."
            )
        low, high = reward_range
        if self.curriculum_target_reward is not None:
            _check_float("curriculum_target_reward", self.curriculum_target_reward)
            if not low < self.curriculum_target_reward < high:
                raise ValueError(
                    f"curriculum_target_reward={self.curriculum_target_reward} lies outside the reward's range "
                    f"curriculum_reward_range=[{low}, {high}]: the adaptive mean could only ever move one way."
                )
        _check_float("curriculum_eta", self.curriculum_eta, "> 0", lambda v: v > 0)
        _check_float("curriculum_alpha", self.curriculum_alpha, "> 0", lambda v: v > 0)
        _check_float("curriculum_reward_ema", self.curriculum_reward_ema, "in (0, 1]", lambda v: 0.0 < v <= 1.0)
        _check_float("curriculum_online_weight", self.curriculum_online_weight, "in [0, 1]", lambda v: 0.0 <= v <= 1.0)
        if self.curriculum_prior_strength is not None:
            _check_float(
                "curriculum_prior_strength", self.curriculum_prior_strength, "in [0, 1e6]", lambda v: 0 <= v <= 1e6
            )
        _check_float("curriculum_posterior_decay", self.curriculum_posterior_decay, "in (0, 1]", lambda v: 0 < v <= 1)
        for name in ("curriculum_half_life_steps", "curriculum_column_half_life_steps"):
            if getattr(self, name) is not None:
                _check_float(name, getattr(self, name), "> 0", lambda v: v > 0)
        if self.curriculum_peer_strength is not None:
            _check_float(
                "curriculum_peer_strength", self.curriculum_peer_strength, "in [0, 1e6]", lambda v: 0 <= v <= 1e6
            )
        _check_float("curriculum_peer_bandwidth", self.curriculum_peer_bandwidth, ">= 0", lambda v: v >= 0)
        _check_float("curriculum_learnability_floor", self.curriculum_learnability_floor, "> 0", lambda v: v > 0)
        _check_float(
            "curriculum_learnability_sharpness", self.curriculum_learnability_sharpness, "> 0", lambda v: v > 0
        )
        _check_float("curriculum_target_pass_rate", self.curriculum_target_pass_rate, "in (0, 1)", lambda v: 0 < v < 1)
        if self.curriculum_success_threshold is not None:
            _check_float("curriculum_success_threshold", self.curriculum_success_threshold)
            if not low < self.curriculum_success_threshold <= high:
                raise ValueError(
                    f"curriculum_success_threshold={self.curriculum_success_threshold} lies outside (low, high] of "
                    f"curriculum_reward_range=[{low}, {high}]: every completion would count as "
                    f"{'solved' if self.curriculum_success_threshold <= low else 'failed'}."
                )
        _check_float("curriculum_levelup_success", self.curriculum_levelup_success, "in (0, 1]", lambda v: 0 < v <= 1)
        _check_float(
            "curriculum_levelup_failure",
            self.curriculum_levelup_failure,
            "in [0, curriculum_levelup_success)",
            lambda v: 0 <= v < self.curriculum_levelup_success,
        )
        for name in ("curriculum_levelup_window_steps", "curriculum_levelup_interval_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}.")
        if isinstance(self.curriculum_task_column, str) and self.curriculum_task_column.strip().lower() in (
            "",
            "none",
        ):
            self.curriculum_task_column = None
        self._check_order()
        delay = self.curriculum_update_delay_steps
        if delay is not None and (isinstance(delay, bool) or not isinstance(delay, int)):
            raise ValueError(f"curriculum_update_delay_steps must be an integer >= 1 (or None), got {delay!r}.")
        if self.curriculum_update_delay_steps is not None and self.curriculum_update_delay_steps < 1:
            raise ValueError(f"curriculum_update_delay_steps must be >= 1, got {self.curriculum_update_delay_steps}.")
        super().__post_init__()

    def _check_order(self) -> None:
        if self.curriculum_order not in CURRICULUM_ORDERS:
            raise ValueError(f"curriculum_order must be one of {CURRICULUM_ORDERS}, got {self.curriculum_order!r}.")
        steps = self.curriculum_list_steps
        if steps is not None and (
            isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= MAX_LIST_STEPS
        ):
            raise ValueError(
                f"curriculum_list_steps must be an integer in [1, {MAX_LIST_STEPS}] (or None), got {steps!r}."
            )
        if steps is not None and (self.curriculum_order != "released" or self.curriculum != "gaussian"):
            raise ValueError(
                "curriculum_list_steps is the length of the released Gaussian list: it means something only with "
                f"curriculum_order released and curriculum gaussian (got {self.curriculum_order!r}, "
                f"{self.curriculum!r})."
            )
        if self.curriculum_order != "released":
            return
        if self.curriculum == "none":
            raise ValueError(
                "curriculum_order='released' writes the released list of a curriculum (uniform, naive or gaussian); "
                "curriculum='none' is TRL's own sampler on the dataset as it is: pick one of those curricula."
            )
        if self.curriculum not in RELEASED_ORDER_CURRICULA:
            raise ValueError(
                f"curriculum_order='released' is the released code's list for {RELEASED_ORDER_CURRICULA}; "
                f"curriculum={self.curriculum!r} chooses while it trains: use curriculum_order step."
            )
        if self.curriculum_online_weight > 0:
            raise ValueError(
                "curriculum_order='released' writes its list before training, so nothing observed online can "
                f"weigh in: set curriculum_online_weight 0 (got {self.curriculum_online_weight})."
            )
        if self.curriculum == "gaussian" and self.curriculum_schedule != "linear":
            raise ValueError(
                "curriculum_order='released' moves the mean linearly, as the released sampler did; "
                f"curriculum_schedule={self.curriculum_schedule!r} belongs to curriculum_order step."
            )
        if self.curriculum == "gaussian" and steps is None and not self.max_steps > 0:
            raise ValueError(
                "curriculum_order='released' with curriculum='gaussian' needs the list's length: set "
                "curriculum_list_steps (the released 2000) or max_steps."
            )

    @property
    def normalised_target_reward(self) -> float:
        low, high = self.curriculum_reward_range
        target = (low + high) / 2 if self.curriculum_target_reward is None else self.curriculum_target_reward
        return (target - low) / (high - low)


@dataclass
class CurriculumGRPOConfig(CurriculumArguments, GRPOConfig):
    """[`~trl.GRPOConfig`] plus the curriculum settings of [`CurriculumArguments`]."""


@dataclass
class CurriculumRLOOConfig(CurriculumArguments, RLOOConfig):
    """[`~trl.RLOOConfig`] plus the curriculum settings of [`CurriculumArguments`]."""


def belief_settings(args, curriculum: str) -> dict:
    """The ``PassRateBelief`` settings (all but the prior strength, which depends on the column) of a model-aware
    ``curriculum`` under ``args`` (a config, or anything with its ``curriculum_*`` attributes)."""
    peers = args.curriculum_peer_strength
    return {
        "half_life_steps": args.curriculum_half_life_steps,
        "column_half_life_steps": args.curriculum_column_half_life_steps,
        "decay": args.curriculum_posterior_decay,
        "peer_strength": PEER_STRENGTH_DEFAULTS[curriculum] if peers is None else peers,
        "peer_bandwidth": args.curriculum_peer_bandwidth,
        "success_threshold": args.curriculum_success_threshold,
    }


def default_belief_settings(curriculum: str) -> dict:
    """What ``belief_settings`` gives with every setting at its default (for benchmarks and simulations)."""
    defaults = {f.name: f.default for f in fields(CurriculumArguments) if f.name.startswith("curriculum_")}
    return belief_settings(SimpleNamespace(**defaults), curriculum)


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


def update_delay_steps(args) -> int:
    """The steps between a chunk's draw and the first step whose draw sees its rewards (a training config's
    ``curriculum_update_delay_steps``, or what its data loading prefetches): a prompt drawn again within them was
    drawn before its last group's rewards reached the curriculum."""
    if args.curriculum_update_delay_steps is not None:
        return args.curriculum_update_delay_steps
    workers = args.dataloader_num_workers
    prefetch = (args.dataloader_prefetch_factor or 2) * workers if workers > 0 else 0
    # accelerate's DataLoaderShard fetches one batch ahead of what the Trainer takes, workers add their queue
    return 1 + math.ceil((1 + prefetch) / args.gradient_accumulation_steps)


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
