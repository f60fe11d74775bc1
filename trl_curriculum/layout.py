"""TRL's batch accounting: which optimizer step each chunk of prompts trains at.

GRPOTrainer (and RLOOTrainer) read their training data through a sampler in ``RepeatSampler``'s layout: a
*chunk* holds ``U = generation_batch_size / num_generations`` unique prompts, each repeated
``G = num_generations`` times contiguously, and the whole chunk is repeated ``R = num_iterations *
steps_per_generation`` times identically. Every rank iterates the same full stream; each dataloader batch
(``per_device_train_batch_size * steps_per_generation`` rows per rank) is one micro-step, and one chunk is
one batch on every rank, so chunk ``c`` of an epoch starts at micro-step ``c * R`` and is generated at
optimizer step ``c * R // GA`` of that epoch (GA = gradient_accumulation_steps).

This module owns that arithmetic and nothing else: the samplers decide what goes into a chunk, the trainer
decides when to ask. Everything here is pure and identical on every rank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ChunkLayout:
    """The shape of the sampler's stream, in TRL's terms.

    Args:
        num_rows (`int`): Rows in the training dataset.
        prompts_per_chunk (`int`): Unique prompts per chunk, ``generation_batch_size // num_generations``.
        num_generations (`int`): Completions per prompt; each index is repeated this many times in a row.
        repeat_count (`int`): ``num_iterations * steps_per_generation``; each chunk is repeated this many times.
        gradient_accumulation_steps (`int`): Micro-steps per optimizer step.
    """

    num_rows: int
    prompts_per_chunk: int
    num_generations: int
    repeat_count: int
    gradient_accumulation_steps: int

    def __post_init__(self):
        for name in ("prompts_per_chunk", "num_generations", "repeat_count", "gradient_accumulation_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"ChunkLayout.{name} must be >= 1, got {getattr(self, name)}.")
        if self.num_rows < self.prompts_per_chunk:
            raise ValueError(
                f"The training dataset has {self.num_rows} rows, fewer than the {self.prompts_per_chunk} unique "
                f"prompts one chunk needs (generation_batch_size / num_generations): a curriculum cannot fill a "
                f"single generation batch. Add rows or lower the batch size."
            )

    @property
    def chunks_per_epoch(self) -> int:
        """Whole chunks in one pass over the data (a trailing partial chunk is dropped, as RepeatSampler does)."""
        return self.num_rows // self.prompts_per_chunk

    @property
    def samples_per_epoch(self) -> int:
        """Indices the sampler yields per epoch: ``len(sampler)``."""
        return self.chunks_per_epoch * self.prompts_per_chunk * self.num_generations * self.repeat_count

    @property
    def micro_steps_per_epoch(self) -> int:
        """Dataloader batches per rank and epoch: one per chunk repetition."""
        return self.chunks_per_epoch * self.repeat_count

    @property
    def steps_per_epoch(self) -> int:
        """Optimizer steps per epoch, as ``Trainer.set_initial_training_values`` counts them."""
        return max(math.ceil(self.micro_steps_per_epoch / self.gradient_accumulation_steps), 1)

    def step_of_chunk(self, epoch: int, chunk: int) -> int:
        """Optimizer step (0-based, over the whole run) at which ``chunk`` of ``epoch`` is generated."""
        return epoch * self.steps_per_epoch + (chunk * self.repeat_count) // self.gradient_accumulation_steps

    def global_chunk(self, epoch: int, chunk: int) -> int:
        """Position of a chunk in the run's stream, counting chunks of earlier epochs."""
        return epoch * self.chunks_per_epoch + chunk

    def epoch_of_step(self, completed_steps: int) -> int:
        """The epoch a run is in after ``completed_steps`` optimizer steps (the Trainer's ``epochs_trained``)."""
        return completed_steps // self.steps_per_epoch

    def micro_step_at(self, completed_steps: int) -> tuple[int, int]:
        """``(epoch, micro-step within the epoch)`` of the next batch after ``completed_steps`` steps.

        This is where the Trainer resumes: it skips ``(completed_steps % steps_per_epoch) * GA`` batches of the
        current epoch.
        """
        epoch = self.epoch_of_step(completed_steps)
        return epoch, (completed_steps % self.steps_per_epoch) * self.gradient_accumulation_steps

    def chunks_in_run(self, total_steps: int) -> int:
        """How many chunks a run of ``total_steps`` optimizer steps trains on, over all its epochs."""
        if total_steps < 1:
            return 0
        last_step = total_steps - 1
        last_epoch = self.epoch_of_step(last_step)
        step_in_epoch = last_step - last_epoch * self.steps_per_epoch
        # Chunk c starts at micro-step c*R; it belongs to a step <= s when c*R <= (s+1)*GA - 1.
        last_chunk = ((step_in_epoch + 1) * self.gradient_accumulation_steps - 1) // self.repeat_count
        return last_epoch * self.chunks_per_epoch + min(last_chunk, self.chunks_per_epoch - 1) + 1
