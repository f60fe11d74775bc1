"""One rank of the 2-process DifficultyCallback test (argv: out dir, city root, model cache)."""

import sys
from pathlib import Path

from factory import citynav_grpo_dataset, tiny_vlm
from test_difficulty_callback import vl_trainer
from two_processes import end_rank

from trl_curriculum.difficulty import DifficultyCallback


def train(out: Path, city_root: str, cache: str) -> tuple[int, dict]:
    model, processor, _ = tiny_vlm(cache)
    callback = DifficultyCallback(rescore_every_steps=2)
    trainer = vl_trainer(
        out / "run",
        model,
        processor,
        citynav_grpo_dataset(city_root),
        callback,
        max_steps=3,
        per_device_train_batch_size=2,
    )
    trainer.train()
    sampler = trainer.curriculum_sampler
    return trainer.accelerator.process_index, {
        "world_size": trainer.accelerator.num_processes,
        "scores": [[round(v, 12) for v in values] for _, values in callback.scores],
        "draws": [sampler.chunk_draw(0, c).indices.tolist() for c in range(3)],
    }


out = Path(sys.argv[1])
end_rank(out, *train(out, sys.argv[2], sys.argv[3]))
