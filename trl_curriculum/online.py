"""The online per-prompt difficulty signal: an EMA of each prompt's group reward, from the rewards TRL gathers.

Every generation, the trainer hands the tracker the chunk's unique prompts and each one's mean reward over its
``num_generations`` completions (normalised to [0, 1] by ``curriculum_reward_range``); rows where every reward
function returned None are NaN and leave the EMA untouched, so it never becomes NaN. The first observation of
a prompt sets its EMA; later ones move it by ``weight``: ``ema <- (1 - weight) ema + weight r``.

Observations are logged by the step they were made at (``step_log.py``), so the state "as of step s" can be
rebuilt exactly for delayed updates; observations no future draw can need are folded into a base array.
The same tracker serves ``curriculum="adaptive"`` and the DifficultyCallback's blending: there is one. The
model-aware curricula's state, a pass-rate belief from the same gathered rewards, is ``belief.py``'s.
"""

from __future__ import annotations

import numpy as np

from . import checkpoint_fields as fields
from .step_log import StepKeyedLog


class RewardTracker(StepKeyedLog):
    """Per-prompt reward EMA with a step-keyed log.

    Args:
        num_rows (`int`): Rows of the training set.
        weight (`float`, defaults to `0.3`): Weight of the newest observation in the EMA, in (0, 1].
    """

    ARRAYS = (("indices", np.int64), ("rewards", np.float64))
    PREFIX = "tracker"
    NAN_OK = True

    def __init__(self, num_rows: int, weight: float = 0.3):
        if not 0.0 < weight <= 1.0:
            raise ValueError(f"curriculum_reward_ema must lie in (0, 1], got {weight}.")
        super().__init__()
        self.weight = float(weight)
        self.base = np.full(num_rows, np.nan)

    def observe(self, step: int, chunk_key: int, indices, rewards) -> bool:
        """Record one chunk's group rewards at ``step``; False (ignored) when that chunk was already observed
        (a resumed run regenerating the chunk it stopped in)."""
        return self._record(step, chunk_key, indices, rewards)

    def _base(self, copy):
        return self.base.copy() if copy else self.base

    def _set_base(self, state):
        self.base = state

    def _check_observation(self, values):
        rewards = values[1]
        bad = ~np.isnan(rewards) & ~((rewards >= 0.0) & (rewards <= 1.0))
        if bad.any():
            return f"group rewards must be normalised to [0, 1] (or NaN: not scored), got {rewards[bad][0]!r}"
        return None

    def _apply(self, ema: np.ndarray, step: int, indices: np.ndarray, rewards: np.ndarray) -> np.ndarray:
        seen = np.isfinite(rewards)
        indices, rewards = indices[seen], rewards[seen]
        fresh = np.isnan(ema[indices])
        ema[indices[fresh]] = rewards[fresh]
        old = indices[~fresh]
        ema[old] = (1.0 - self.weight) * ema[old] + self.weight * rewards[~fresh]
        return ema

    def ema_through(self, step: int) -> np.ndarray:
        """The EMA after every observation made at steps <= ``step`` (NaN: not seen yet)."""
        return self.state_through(step)

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta, arrays = self._log_state()
        # a copy: later folds change the base in place, which would change a state dict held in memory
        return {"weight": self.weight, **meta}, {"tracker_base": self._base(copy=True), **arrays}

    def load_state_dict(
        self, meta: dict, arrays: dict[str, np.ndarray], last_chunk_max: int, last_step_max: int
    ) -> None:
        weight = fields.number(meta, "weight", 0.0, 1.0)
        if weight != self.weight:
            raise ValueError(
                f"The checkpoint's reward tracker has curriculum_reward_ema={weight} but this run has {self.weight}: "
                "resuming would not continue the same curriculum."
            )
        base = fields.array(arrays, "tracker_base", np.float64, low=0.0, high=1.0, size=self.base.size, nan_ok=True)
        self._load_log(meta, arrays, self.base.size, last_chunk_max, last_step_max)
        self.base = base


def blend(prior: np.ndarray, ema: np.ndarray, weight: float) -> np.ndarray:
    """Difficulty the sampler uses: ``(1 - w) prior + w (1 - ema)`` where a prompt was seen, the prior elsewhere."""
    return np.where(np.isnan(ema), prior, (1.0 - weight) * prior + weight * (1.0 - ema))


def normalise_rewards(rewards, reward_range: tuple[float, float]) -> np.ndarray:
    """Map rewards from ``[low, high]`` onto [0, 1] (clipped); NaN stays NaN."""
    low, high = reward_range
    return np.clip((np.asarray(rewards, dtype=np.float64) - low) / (high - low), 0.0, 1.0)
