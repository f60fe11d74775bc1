"""CurriculumGRPOConfig / CurriculumRLOOConfig: TRL's configs with the curriculum settings (``CurriculumArguments``).

The settings are validated when a config is made (``__post_init__``), each refusal naming the setting and its
value, so a bad flag fails before a model loads. ``CURRICULUM_SETTINGS`` lists the fields each curriculum reads
(what decides its stream), and ``belief_settings`` resolves a model-aware curriculum's belief from a config, its
per-curriculum defaults included (``PEER_STRENGTH_DEFAULTS``; ``default_belief_settings`` with every setting at
its default), as ``update_delay_steps`` resolves the steps between a chunk's draw and the first draw that sees its
rewards: the trainer and the benchmarks' bookkeeping read the same resolutions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from numbers import Real
from types import SimpleNamespace

import numpy as np
from trl import GRPOConfig, RLOOConfig

from .released_order import CURRICULUM_ORDERS, RELEASED_ORDER_CURRICULA
from .scales import DIFFICULTY_SCALES
from .schedules import SCHEDULES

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
# the released list is one row index per entry: 10^7 list steps is 20 million rows of 2 prompts (160 MB)
MAX_LIST_STEPS = 10_000_000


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
            prompts not drawn since move with it. 0: no pooling; else >= 1 (peers that tell anything are worth at
            least the one observation of Jeffreys' prior they replace). `None`: 8 for thompson, 0 for learnability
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
            "belief), 'thompson' (Thompson-sampled pass rates nearest a target), 'levelup' (reasoning-gym's "
            "level-up rule over each task's levels), 'naive' (ranked easy to hard), 'uniform' (random chunks) or "
            "'none' (TRL's sampler).",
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
                "curriculum_peer_strength",
                self.curriculum_peer_strength,
                "that is 0 (no pooling) or in [1, 1e6] (peers are worth at least Jeffreys' one observation)",
                lambda v: v == 0 or 1 <= v <= 1e6,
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
