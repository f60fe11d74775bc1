"""One rank of the 2-process model-aware curriculum test (argv: out dir, then the curricula, each trained in turn in
the same process group: one launch for all of them)."""

import sys
from pathlib import Path

from factory import grpo_trainer, row_reward, text_dataset
from two_processes import end_rank


def train(out: Path, curriculum: str) -> tuple[int, dict]:
    trainer = grpo_trainer(
        out / "run",
        dataset=text_dataset(40),
        reward_funcs=row_reward,
        curriculum=curriculum,
        max_steps=6,
        per_device_train_batch_size=2,
    )
    trainer.train()
    sampler = trainer.curriculum_sampler
    rows, wins, losses = sampler.belief.evidence_through(99)
    return trainer.accelerator.process_index, {
        "world_size": trainer.accelerator.num_processes,
        "evidence": [rows.tolist(), wins.tolist(), losses.tolist()],
        "draws": [sampler.chunk_draw(0, c).indices.tolist() for c in range(6)],
    }


out = Path(sys.argv[1])
trained = {curriculum: train(out / curriculum, curriculum) for curriculum in sys.argv[2:]}
rank = next(iter(trained.values()))[0]  # one process: every trainer's process index is its rank
end_rank(out, rank, {curriculum: record for curriculum, (_, record) in trained.items()})
