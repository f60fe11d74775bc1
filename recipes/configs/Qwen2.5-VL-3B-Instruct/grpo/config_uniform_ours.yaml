# GRPO on CityNav with Qwen2.5-VL-3B-Instruct: the paper's Random baseline (uniform chunks), with OUR choices where we differ from the
# released code (README, "Reproducing the paper"): rank-scaled difficulty, LoRA on the LM's attention
# only, a constant learning rate, TRL's default loss aggregation (dapo), ~1 MP map images, the paper's
# appendix prompt, our strict evaluation protocol. For the released setup use config_uniform.yaml.
# Shared with the paper: lr 1e-5, mu0 0, sigma 0.3, 2,000 steps, 2 prompts per step; FlightGPT's 4
# generations, LoRA r64 / alpha 128, bf16, gradient checkpointing, ZeRO-2, beta 0.04, 512 completion
# tokens, temperature 1. 2 prompts per step = per_device_train_batch_size 4 x 2 GPUs / 4 generations;
# on N GPUs keep per_device x N / num_generations = 2.
#   accelerate launch --config_file recipes/accelerate_configs/zero2.yaml recipes/grpo_citynav.py \
#       --config recipes/configs/Qwen2.5-VL-3B-Instruct/grpo/config_uniform_ours.yaml --citynav_root /data/citynav
model_name_or_path: Qwen/Qwen2.5-VL-3B-Instruct
dtype: bfloat16
attn_implementation: flash_attention_2
use_peft: true
lora_r: 64
lora_alpha: 128
lora_dropout: 0.05
lora_target_modules: [q_proj, k_proj, v_proj, o_proj]   # the language model's attention: the vision tower stays frozen
output_dir: outputs/Qwen2.5-VL-3B-Instruct/grpo-uniform-ours
bf16: true
gradient_checkpointing: true
seed: 42
curriculum: uniform
max_steps: 2000
learning_rate: 1.0e-5
lr_scheduler_type: constant
per_device_train_batch_size: 4
gradient_accumulation_steps: 1
num_generations: 4
max_completion_length: 512
temperature: 1.0
beta: 0.04
epsilon: 0.2
logging_steps: 10
save_strategy: steps
save_steps: 250
report_to: tensorboard
max_pixels: 1003520            # 1,280 visual tokens per map image
eval_splits: [val_seen, val_unseen, test_unseen]
eval_max_new_tokens: 512
