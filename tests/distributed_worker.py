"""One rank of the 2-process test (launched by torch.distributed.run from tests/test_trainer.py)."""

import dataclasses
import sys
from pathlib import Path

from factory import StepRecorder, grpo_trainer, text_dataset
from two_processes import end_rank


def train(out: Path) -> tuple[int, dict]:
    recorder = StepRecorder()
    trainer = grpo_trainer(
        out / "run",
        dataset=text_dataset(40),
        reward_funcs=recorder,
        curriculum="gaussian",
        max_steps=5,
        per_device_train_batch_size=2,
    )
    trainer.train()
    sampler = trainer.curriculum_sampler
    return trainer.accelerator.process_index, {
        "world_size": trainer.accelerator.num_processes,
        "layout": dataclasses.asdict(sampler.layout),
        "total_steps": trainer.state.max_steps,
        "rows_by_step": recorder.rows_by_step(),
        "draws": [sampler.chunk_draw(0, c).indices.tolist() for c in range(5)],
        "mu": [h.get("curriculum/mu") for h in trainer.state.log_history],
    }


out = Path(sys.argv[1])
end_rank(out, *train(out))
