"""The online per-prompt difficulty signal: an EMA of each prompt's group reward, from the rewards TRL gathers.

Every generation, the trainer hands the tracker the chunk's unique prompts and each one's mean reward over its
``num_generations`` completions (normalised to [0, 1] by ``curriculum_reward_range``); rows where every reward
function returned None are NaN and leave the EMA untouched, so it never becomes NaN. The first observation of
a prompt sets its EMA; later ones move it by ``weight``: ``ema <- (1 - weight) ema + weight r``.

Observations are logged by the step they were made at, so the state "as of step s" can be rebuilt exactly for
the delayed updates of ``timeline.py``; observations no future draw can need are folded into a base array.
The same tracker serves ``curriculum="adaptive"`` and the DifficultyCallback's blending: there is one.
"""

from __future__ import annotations

import numpy as np


class RewardTracker:
    """Per-prompt reward EMA with a step-keyed log.

    Args:
        num_rows (`int`): Rows of the training set.
        weight (`float`, defaults to `0.3`): Weight of the newest observation in the EMA, in (0, 1].
    """

    def __init__(self, num_rows: int, weight: float = 0.3):
        if not 0.0 < weight <= 1.0:
            raise ValueError(f"curriculum_reward_ema must lie in (0, 1], got {weight}.")
        self.weight = float(weight)
        self.base = np.full(num_rows, np.nan)
        self.folded = 0
        self.pending: list[tuple[int, np.ndarray, np.ndarray]] = []
        self.last_chunk = -1

    def observe(self, step: int, chunk_key: int, indices, rewards) -> bool:
        """Record one chunk's group rewards at ``step``; False (ignored) when that chunk was already observed
        (a resumed run regenerating the chunk it stopped in)."""
        if chunk_key <= self.last_chunk:
            return False
        self.last_chunk = int(chunk_key)
        self.pending.append((int(step), np.asarray(indices, dtype=np.int64), np.asarray(rewards, dtype=np.float64)))
        return True

    def _apply(self, ema: np.ndarray, indices: np.ndarray, rewards: np.ndarray) -> None:
        seen = np.isfinite(rewards)
        indices, rewards = indices[seen], rewards[seen]
        fresh = np.isnan(ema[indices])
        ema[indices[fresh]] = rewards[fresh]
        old = indices[~fresh]
        ema[old] = (1.0 - self.weight) * ema[old] + self.weight * rewards[~fresh]

    def ema_through(self, step: int) -> np.ndarray:
        """The EMA after every observation made at steps <= ``step`` (NaN: not seen yet)."""
        ema = self.base.copy()
        for observed, indices, rewards in self.pending:
            if observed <= step:
                self._apply(ema, indices, rewards)
        return ema

    def through_key(self, step: int) -> int:
        """An id of ``ema_through(step)``: how many observations it includes."""
        return self.folded + sum(1 for observed, _, _ in self.pending if observed <= step)

    def fold(self, through_step: int) -> None:
        """Merge observations at steps <= ``through_step`` into the base (no future draw needs them apart)."""
        keep = []
        for entry in self.pending:
            if entry[0] <= through_step:
                self._apply(self.base, entry[1], entry[2])
                self.folded += 1
            else:
                keep.append(entry)
        self.pending = keep

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta = {"weight": self.weight, "last_chunk": self.last_chunk, "folded": self.folded,
                "pending_steps": [s for s, _, _ in self.pending]}
        arrays = {"tracker_base": self.base}
        for i, (_, indices, rewards) in enumerate(self.pending):
            arrays[f"tracker_indices_{i}"] = indices
            arrays[f"tracker_rewards_{i}"] = rewards
        return meta, arrays

    def load_state_dict(self, meta: dict, arrays: dict[str, np.ndarray]) -> None:
        self.weight = float(meta["weight"])
        self.last_chunk = int(meta["last_chunk"])
        self.folded = int(meta["folded"])
        self.base = np.asarray(arrays["tracker_base"], dtype=np.float64)
        self.pending = [
            (int(step), np.asarray(arrays[f"tracker_indices_{i}"], dtype=np.int64),
             np.asarray(arrays[f"tracker_rewards_{i}"], dtype=np.float64))
            for i, step in enumerate(meta["pending_steps"])
        ]


def blend(prior: np.ndarray, ema: np.ndarray, weight: float) -> np.ndarray:
    """Difficulty the sampler uses: ``(1 - w) prior + w (1 - ema)`` where a prompt was seen, the prior elsewhere."""
    return np.where(np.isnan(ema), prior, (1.0 - weight) * prior + weight * (1.0 - ema))


def normalise_rewards(rewards, reward_range: tuple[float, float]) -> np.ndarray:
    """Map rewards from ``[low, high]`` onto [0, 1] (clipped); NaN stays NaN."""
    low, high = reward_range
    return np.clip((np.asarray(rewards, dtype=np.float64) - low) / (high - low), 0.0, 1.0)
