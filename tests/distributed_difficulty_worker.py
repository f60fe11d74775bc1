"""One rank of the 2-process DifficultyCallback test."""

import json
import sys
from pathlib import Path

from factory import citynav_grpo_dataset, tiny_vlm
from test_difficulty_callback import vl_trainer

from trl_curriculum.cli_args import end_process_group
from trl_curriculum.difficulty import DifficultyCallback

city_root, cache, out = sys.argv[1], sys.argv[2], Path(sys.argv[3])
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
record = {
    "world_size": trainer.accelerator.num_processes,
    "scores": [[round(v, 12) for v in values] for _, values in callback.scores],
    "draws": [sampler.chunk_draw(0, c).indices.tolist() for c in range(3)],
}
(out / f"rank{trainer.accelerator.process_index}.json").write_text(json.dumps(record))
end_process_group()  # else gloo's threads may abort the exit (SIGABRT after the work is done)
