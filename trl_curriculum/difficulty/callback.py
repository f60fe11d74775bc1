"""``DifficultyCallback``: SA-DE inside a CurriculumGRPOTrainer run.

- At train begin, when the training set has no difficulty column (and a resumed checkpoint brought none), it
  scores the set with the model being trained (the paper scores once with the base model) and hands the
  difficulties to the sampler before the first draw.
- With ``rescore_every_steps``, it re-scores with the current policy every N optimizer steps (ours: the paper
  does not re-estimate). The new difficulties take effect ``curriculum_update_delay_steps`` steps later, because
  the dataloader has already drawn the next steps' prompts; they are saved in checkpoints with the sampler.
- To blend in an online signal from each prompt's rewards, set ``curriculum_online_weight > 0`` on the config:
  the trainer's one reward tracker (``trl_curriculum.online``) feeds it, whether or not this callback re-scores.

Every rank scores its share of the rows (the same number of batches on each, as sharded models require) and the
results are gathered, so all ranks hand the sampler the very same numbers.
"""

from __future__ import annotations

from transformers import TrainerCallback

from .scorer import DifficultyEstimator, score_dataset


class DifficultyCallback(TrainerCallback):
    """Scores (and optionally re-scores) the training set's difficulty with the policy's attention.

    Args:
        rescore_every_steps (`int`, *optional*): Re-score every N optimizer steps with the current policy.
        batch_size (`int`, defaults to `4`): Rows per scoring forward.
        image_column, prompt_column, target_column, mask_column (`str`): Columns read (see ``score_dataset``).
        layer_fusion (`str`, defaults to `"linear"`), last_k (`int`), layer (`int`): Layer fusion (see ``attention``).
    """

    scores_missing_difficulty = True

    def __init__(
        self,
        rescore_every_steps: int | None = None,
        batch_size: int = 4,
        image_column: str = "image",
        prompt_column: str = "prompt",
        target_column: str | None = "target_phrase",
        mask_column: str = "target_polygon_px",
        layer_fusion: str = "linear",
        last_k: int = 4,
        layer: int = -1,
    ):
        if rescore_every_steps is not None and rescore_every_steps < 1:
            raise ValueError(f"rescore_every_steps must be >= 1, got {rescore_every_steps}.")
        self.rescore_every_steps = rescore_every_steps
        self.batch_size = batch_size
        self.columns = {
            "image_column": image_column,
            "prompt_column": prompt_column,
            "target_column": target_column,
            "mask_column": mask_column,
        }
        self.fusion = {"layer_fusion": layer_fusion, "last_k": last_k, "layer": layer}
        self.trainer = None
        self.scores: list[tuple[int, list[float]]] = []  # (global step when scored, difficulties): for plots

    def bind_curriculum_trainer(self, trainer) -> None:
        """Called by the curriculum trainer it is given to (callbacks do not otherwise see their trainer)."""
        self.trainer = trainer

    def score(self) -> list[float]:
        """Difficulties of every training row, with the trainer's current model, identical on every rank."""
        trainer = self.trainer
        accelerator = trainer.accelerator
        model = accelerator.unwrap_model(trainer.model)
        if hasattr(model, "get_base_model"):  # PEFT: the adapters stay active inside the base model
            model = model.get_base_model()
        estimator = DifficultyEstimator(model, trainer.processing_class, **self.fusion)
        dataset = trainer.train_dataset
        ranks, rank = accelerator.num_processes, accelerator.process_index
        rows = list(range(len(dataset)))
        per_rank = -(-len(rows) // ranks)
        per_rank = -(-per_rank // self.batch_size) * self.batch_size  # whole batches, the same count on every rank
        mine = rows[rank * per_rank : (rank + 1) * per_rank]
        padded = mine + [mine[-1] if mine else 0] * (per_rank - len(mine))
        scored = score_dataset(
            estimator,
            dataset.select(padded),
            batch_size=self.batch_size,
            show_progress=accelerator.is_main_process,
            **self.columns,
        )["difficulty"]
        local = list(zip(mine, scored[: len(mine)]))
        if ranks > 1:
            from accelerate.utils import gather_object

            local = gather_object(local)
        values = dict(local)
        return [values[i] for i in rows]

    def on_train_begin(self, args, state, control, **kwargs):
        sampler = self._sampler()
        if sampler is not None and not sampler.has_difficulty:
            values = self.score()
            sampler.set_difficulty(values, effective_step=state.global_step)
            self.scores.append((state.global_step, values))

    def on_step_end(self, args, state, control, **kwargs):
        sampler = self._sampler()
        every = self.rescore_every_steps
        if sampler is None or every is None or state.global_step % every or state.global_step >= state.max_steps:
            return
        values = self.score()
        sampler.set_difficulty(values, effective_step=state.global_step + sampler.update_delay_steps)
        self.scores.append((state.global_step, values))

    def _sampler(self):
        if self.trainer is None:
            raise RuntimeError("DifficultyCallback must be given to a CurriculumGRPOTrainer (callbacks=[...]).")
        return self.trainer.curriculum_sampler
