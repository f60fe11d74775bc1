"""The difficulties a sampler uses at each optimizer step: versions keyed by the step they take effect at.

A curriculum's difficulties can change during training (SA-DE re-scoring with the current policy, or an online
reward signal). The dataloader prefetches, so an update must never touch a chunk that may already have been
drawn: it takes effect ``curriculum_update_delay_steps`` steps after it is made, a fixed delay saved with the
state, so a resumed run draws exactly what the uninterrupted run drew. Values are on the sampler's [0, 1] axis
(already scaled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import checkpoint_fields as fields


@dataclass(frozen=True)
class DifficultyVersion:
    """One set of difficulties (scaled to [0, 1]) and the first step it applies to."""

    effective_step: int
    values: np.ndarray
    version: int


class DifficultyTimeline:
    """Difficulty versions in effective-step order; ``at(step)`` is the one in force at that step."""

    def __init__(self):
        self.versions: list[DifficultyVersion] = []
        self._next_version = 0

    def __bool__(self) -> bool:
        return bool(self.versions)

    def schedule(self, values: np.ndarray, effective_step: int) -> DifficultyVersion:
        """Add difficulties that apply from ``effective_step`` on (replacing a version due at the same step)."""
        values = np.asarray(values, dtype=np.float64)
        if self.versions and effective_step < self.versions[-1].effective_step:
            raise ValueError(
                f"A difficulty update for step {effective_step} comes after one for step "
                f"{self.versions[-1].effective_step}: updates must take effect in order."
            )
        if self.versions and effective_step == self.versions[-1].effective_step:
            self.versions.pop()
        version = DifficultyVersion(int(effective_step), values, self._next_version)
        self._next_version += 1
        self.versions.append(version)
        return version

    def at(self, step: int) -> DifficultyVersion:
        """The version in force at ``step``; before the first (a resumed run replaying skipped chunks), the oldest."""
        if not self.versions:
            raise ValueError(
                "No difficulties yet: give the dataset a difficulty column, or add a DifficultyCallback to score it."
            )
        current = self.versions[0]
        for version in self.versions[1:]:
            if version.effective_step > step:
                break
            current = version
        return current

    def prune(self, completed_steps: int) -> None:
        """Forget versions no future draw can need (draws come at steps >= ``completed_steps``)."""
        while len(self.versions) > 1 and self.versions[1].effective_step <= completed_steps:
            self.versions.pop(0)

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        """``(json-able metadata, arrays)``."""
        meta = {
            "effective_steps": [v.effective_step for v in self.versions],
            "next_version": self._next_version,
            "versions": [v.version for v in self.versions],
        }
        return meta, {f"timeline_{i}": v.values for i, v in enumerate(self.versions)}

    def load_state_dict(self, meta: dict, arrays: dict[str, np.ndarray], num_rows: int) -> None:
        """Restore from ``state_dict``; every version must hold ``num_rows`` values in [0, 1], in step order."""
        steps, versions = fields.field(meta, "effective_steps"), fields.field(meta, "versions")
        if not isinstance(steps, list) or not isinstance(versions, list) or len(steps) != len(versions):
            raise ValueError("fields 'effective_steps' and 'versions' must be lists of the same length")
        loaded = []
        for i, (step, version) in enumerate(zip(steps, versions)):
            entry = {"effective_step": step, "version": version}
            values = fields.array(arrays, f"timeline_{i}", np.float64, low=0.0, high=1.0, size=num_rows)
            loaded.append(
                DifficultyVersion(
                    fields.integer(entry, "effective_step", 0), values, fields.integer(entry, "version", 0)
                )
            )
        if any(b.effective_step < a.effective_step for a, b in zip(loaded, loaded[1:])):
            raise ValueError("field 'effective_steps' is not in order")
        self.versions = loaded
        self._next_version = fields.integer(meta, "next_version", len(loaded))
