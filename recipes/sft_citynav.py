"""The paper's SFT warm start on CityNav (TRL SFTTrainer; LoRA with --use_peft), before GRPO.

    accelerate launch recipes/sft_citynav.py                      # embedded default: tiny model, synthetic city
    accelerate launch --config_file recipes/accelerate_configs/zero2.yaml recipes/sft_citynav.py \
        --config recipes/configs/Qwen2.5-VL-7B-Instruct/sft/config_citynav.yaml --citynav_root /data/citynav

Rows are the map image and the paper's prompt, answered by a templated reasoning trace that names the landmark
box, then the target location (``citynav.build``). Without --config and without a model it reads
recipes/configs/tiny-cpu/sft/config_citynav.yaml.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from embedded_default import with_embedded_default
from trl import ModelConfig, SFTConfig, SFTTrainer, TrlParser, get_peft_config

from citynav.pipeline import CityNavDataArguments, cached_dataset, data_root, load_vision_model
from citynav.report import PIPELINE_ONLY_NOTE

DEFAULT_CONFIG = Path(__file__).parent / "configs" / "tiny-cpu" / "sft" / "config_citynav.yaml"


@dataclass
class SFTCityNavArguments(CityNavDataArguments):
    """Script arguments of the CityNav SFT recipe (plus ``CityNavDataArguments``)."""

    train_split: str = field(default="train_seen", metadata={"help": "Split to fine-tune on."})
    train_limit: int | None = field(default=None, metadata={"help": "Only the first N episodes."})
    tiny_max_image_tokens: int = field(default=64, metadata={"help": "Visual tokens per image of the tiny default model."})


def main(script_args, training_args, model_args):
    root = data_root(script_args, training_args.output_dir)
    dataset = cached_dataset(script_args, root, training_args.output_dir, script_args.train_split, "sft", script_args.train_limit)
    model, processor, tiny = load_vision_model(model_args, script_args.tiny_max_image_tokens)
    if tiny:
        print(PIPELINE_ONLY_NOTE)
    trainer = SFTTrainer(model=model, args=training_args, train_dataset=dataset, processing_class=processor,
                         peft_config=get_peft_config(model_args))
    trainer.train(resume_from_checkpoint=training_args.resume_from_checkpoint)
    trainer.save_model(training_args.output_dir)
    if trainer.accelerator.is_main_process:
        processor.save_pretrained(training_args.output_dir)
        losses = [h["loss"] for h in trainer.state.log_history if "loss" in h]
        if losses:
            print(f"SFT loss {losses[0]:.3f} -> {losses[-1]:.3f} over {trainer.state.global_step} steps; saved to {training_args.output_dir}")
    return trainer


if __name__ == "__main__":
    parser = TrlParser((SFTCityNavArguments, SFTConfig, ModelConfig))
    main(*parser.parse_args_and_config(with_embedded_default(sys.argv[1:], DEFAULT_CONFIG)))
