"""The paper's SFT warm start on CityNav (TRL SFTTrainer; LoRA with --use_peft), before GRPO.

    accelerate launch recipes/sft_citynav.py                      # embedded default: tiny model, synthetic city
    accelerate launch --config_file recipes/accelerate_configs/zero3.yaml recipes/sft_citynav.py \
        --config recipes/configs/Qwen2.5-VL-7B-Instruct/sft/config_citynav.yaml --citynav_root /data/citynav

Rows are the map image and the paper's prompt, answered by a templated reasoning trace that names the landmark
box, then the target location (``citynav.build``), or, with ``--sft_answers released``, FlightGPT's released
demonstrations (``citynav.demonstrations``). Without --config and without a model it reads
recipes/configs/tiny-cpu/sft/config_citynav.yaml.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from embedded_default import with_embedded_default
from trl import ModelConfig, SFTConfig, SFTTrainer, TrlParser

from citynav.demonstrations import load_demonstrations
from citynav.pipeline import (
    CityNavTrainingArguments,
    load_vision_model,
    merge_lora,
    merge_saved_adapter,
    peft_config_for,
    save_run_settings,
    training_inputs,
)
from citynav.report import PIPELINE_ONLY_NOTE
from trl_curriculum.cli_args import run_script  # noqa: E402

DEFAULT_CONFIG = Path(__file__).parent / "configs" / "tiny-cpu" / "sft" / "config_citynav.yaml"


@dataclass
class SFTCityNavArguments(CityNavTrainingArguments):
    """Script arguments of the CityNav SFT recipe (plus ``CityNavTrainingArguments``).

    Args:
        sft_loss: ``response`` (FlightGPT: the loss on the answer only, rows as prompt + completion) or
            ``sequence`` (every token, rows as one conversation).
        merge_adapter: With --use_peft, also write the adapter merged into its base to ``<output_dir>/merged``,
            the model FlightGPT hands to RL (``grpo_citynav.py`` takes either that or the adapter itself).
        sft_answers: ``templated`` (each row answered by ``citynav.build.reasoning_trace``: the landmark, a compass
            direction, a distance) or ``released`` (FlightGPT's released demonstrations, ``citynav.demonstrations``).
        demonstrations_file / demonstrations_image_root: ``sft_answers released``: the demonstrations file (default
            ``<citynav_root>/cleaned_final.json``) and where its relative image paths are read (default its folder).
    """

    sft_loss: str = field(
        default="response",
        metadata={
            "help": "'response': the loss on the answer only (FlightGPT); 'sequence': on every token.",
            "choices": ["response", "sequence"],
        },
    )
    merge_adapter: bool = field(
        default=False, metadata={"help": "With --use_peft, also save the merged model to <output_dir>/merged."}
    )
    sft_answers: str = field(
        default="templated",
        metadata={
            "help": "'templated': rows rendered from the data with a templated answer; 'released': FlightGPT's "
            "released demonstrations (cleaned_final.json).",
            "choices": ["templated", "released"],
        },
    )
    demonstrations_file: str | None = field(
        default=None,
        metadata={"help": "sft_answers released: FlightGPT's cleaned_final.json (default <citynav_root>/ that name)."},
    )
    demonstrations_image_root: str | None = field(
        default=None,
        metadata={"help": "Where the demonstrations' relative image paths are read (default: its folder)."},
    )

    def __post_init__(self):
        super().__post_init__()
        if self.sft_answers == "released" and self.prompt != "released":
            raise ValueError(
                "sft_answers released trains on FlightGPT's demonstrations, whose prompts are in the released "
                f"wording, but prompt is {self.prompt!r}: the run would record that wording for its evaluation. "
                "Pass --prompt released."
            )

    def demonstrations_path(self) -> Path:
        """The demonstrations file ``sft_answers released`` trains on; its absence is named with the way out."""
        if self.demonstrations_file is not None:
            path = Path(self.demonstrations_file)
        elif self.citynav_root is not None:
            path = Path(self.citynav_root) / "cleaned_final.json"
        else:
            path = None
        if path is None or not path.is_file():
            raise FileNotFoundError(
                "sft_answers released trains on FlightGPT's released SFT demonstrations (cleaned_final.json: its "
                "README has it downloaded to LLaMA-Factory/data), "
                + (f"which is not at {path}" if path else "and no --citynav_root or --demonstrations_file says where")
                + ". Pass --demonstrations_file <path>, or --sft_answers templated for our templated answers (a "
                "row of the README's reproduction table)."
            )
        return path


def main(script_args, training_args, model_args):
    task = "sft_completion" if script_args.sft_loss == "response" else "sft"
    if script_args.sft_answers == "released":  # checked whole before the model loads
        demonstrations = script_args.demonstrations_path()
        dataset = load_demonstrations(
            demonstrations,
            script_args.demonstrations_image_root,
            prompt_completion=script_args.sft_loss == "response",
            limit=script_args.train_limit,
        )
        print(f"Training on {len(dataset)} released demonstrations from {demonstrations}.")
        model, processor, tiny = load_vision_model(
            model_args, script_args.tiny_max_image_tokens, script_args.max_pixels
        )
    else:
        _, dataset, model, processor, tiny = training_inputs(script_args, model_args, training_args.output_dir, task)
    save_run_settings(script_args, training_args.output_dir)  # its evaluation (and RL from it) reads these back
    if tiny:
        print(PIPELINE_ONLY_NOTE)
    trainer = SFTTrainer(
        model=model,
        args=training_args,
        train_dataset=dataset,
        processing_class=processor,
        peft_config=peft_config_for(model_args, script_args.lora_scope),
    )
    trainer.train(resume_from_checkpoint=training_args.resume_from_checkpoint)
    trainer.save_model(training_args.output_dir)
    if trainer.accelerator.is_main_process:
        processor.save_pretrained(training_args.output_dir)
        losses = [h["loss"] for h in trainer.state.log_history if "loss" in h]
        if losses:
            print(
                f"SFT loss {losses[0]:.3f} -> {losses[-1]:.3f} over {trainer.state.global_step} steps; "
                f"saved to {training_args.output_dir}"
            )
    if script_args.merge_adapter:
        _write_merged(trainer, script_args, model_args, processor)
    return trainer


def _write_merged(trainer, script_args, model_args, processor) -> None:
    """``<output_dir>/merged``: the adapter merged into its base. Sharded parameters (ZeRO-3, FSDP) are whole only
    in the saved adapter, so there the main process merges it from disk onto a fresh copy of the base, on CPU."""
    output_dir = Path(trainer.args.output_dir)
    merged = output_dir / "merged"
    if not hasattr(trainer.model, "merge_and_unload"):
        print("--merge_adapter: the model was trained without --use_peft, so it is already whole.")
        return
    sharded = trainer.is_fsdp_enabled or (
        trainer.is_deepspeed_enabled and trainer.accelerator.state.deepspeed_plugin.zero_stage == 3
    )
    trainer.accelerator.wait_for_everyone()  # every rank has written its part of the adapter
    if trainer.accelerator.is_main_process:
        if sharded:
            model = merge_saved_adapter(output_dir, model_args)
        else:
            model = merge_lora(trainer.accelerator.unwrap_model(trainer.model))
        model.save_pretrained(merged)
        processor.save_pretrained(merged)
        save_run_settings(script_args, merged)
        print(f"Merged the adapter into its base{' (from the saved adapter)' if sharded else ''}: {merged}")
    trainer.accelerator.wait_for_everyone()


if __name__ == "__main__":
    parser = TrlParser((SFTCityNavArguments, SFTConfig, ModelConfig))
    run_script(main, parser, with_embedded_default(sys.argv[1:], DEFAULT_CONFIG), "sft_citynav.py")
