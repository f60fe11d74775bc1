# The paper's SFT warm start on CityNav with Qwen2.5-VL-3B-Instruct: batch 16, lr 2e-5, 2 epochs;
# LoRA r16 as FlightGPT (vision tower frozen), cosine schedule with 10% warm-up.
# Batch 16 = per_device 2 x gradient_accumulation 4 x 2 GPUs.
# LoRA on every language-model linear layer, the loss on the answer only, and the merged model written for
# RL, as FlightGPT.
# Then GRPO from it: --model_name_or_path <output_dir>/merged (or <output_dir>, the adapter).
#   accelerate launch --config_file recipes/accelerate_configs/zero2.yaml recipes/sft_citynav.py \
#       --config recipes/configs/Qwen2.5-VL-3B-Instruct/sft/config_citynav.yaml --citynav_root /data/citynav
model_name_or_path: Qwen/Qwen2.5-VL-3B-Instruct
dtype: bfloat16
attn_implementation: flash_attention_2
use_peft: true
lora_r: 16
lora_alpha: 32
lora_dropout: 0.05
lora_scope: language_model_linear   # FlightGPT: LoRA on every LM linear layer, the vision tower frozen
output_dir: outputs/Qwen2.5-VL-3B-Instruct/sft
bf16: true
gradient_checkpointing: true
seed: 42
num_train_epochs: 2
learning_rate: 2.0e-5
lr_scheduler_type: cosine
warmup_steps: 0.1            # a float below 1 is a fraction of the run (transformers 5)
per_device_train_batch_size: 2
gradient_accumulation_steps: 4
max_length: null
logging_steps: 10
save_strategy: epoch
report_to: tensorboard
sft_loss: response                  # FlightGPT: the loss on the answer only
merge_adapter: true                 # FlightGPT merges the SFT adapter before RL: <output_dir>/merged
max_pixels: 1003520
