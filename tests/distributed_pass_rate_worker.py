"""One rank of the 2-process model-aware curriculum test (argv: out dir, curriculum)."""

import json
import sys
from pathlib import Path

from factory import grpo_trainer, text_dataset

from trl_curriculum.cli_args import end_process_group

out, curriculum = Path(sys.argv[1]), sys.argv[2]


def row_reward(completions, row_id, **kwargs):
    return [float(r % 4 == 0) + 0.01 * (len(c) % 3) for r, c in zip(row_id, completions)]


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
record = {
    "world_size": trainer.accelerator.num_processes,
    "evidence": [rows.tolist(), wins.tolist(), losses.tolist()],
    "draws": [sampler.chunk_draw(0, c).indices.tolist() for c in range(6)],
}
(out / f"rank{trainer.accelerator.process_index}.json").write_text(json.dumps(record))
end_process_group()  # else gloo's threads may abort the exit (SIGABRT after the work is done)
