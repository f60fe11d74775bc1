"""One rank of the 2-process adaptive-curriculum test (argv: out dir)."""

import sys
from pathlib import Path

from factory import grpo_trainer, row_reward, text_dataset
from two_processes import end_rank


def train(out: Path) -> tuple[int, dict]:
    trainer = grpo_trainer(
        out / "run",
        dataset=text_dataset(40),
        reward_funcs=row_reward,
        curriculum="adaptive",
        curriculum_online_weight=0.5,
        curriculum_eta=0.1,
        max_steps=6,
        per_device_train_batch_size=2,
    )
    trainer.train()
    sampler = trainer.curriculum_sampler
    return trainer.accelerator.process_index, {
        "world_size": trainer.accelerator.num_processes,
        "history": sampler.controller.history,
        "ema": [None if v != v else v for v in trainer.curriculum_tracker.ema_through(99).tolist()],
        "draws": [sampler.chunk_draw(0, c).indices.tolist() for c in range(6)],
    }


out = Path(sys.argv[1])
end_rank(out, *train(out))
