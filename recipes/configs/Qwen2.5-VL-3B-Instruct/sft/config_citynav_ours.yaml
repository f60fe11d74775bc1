# The SFT warm start on CityNav with Qwen2.5-VL-3B-Instruct, with OUR choices where we differ from the released
# code (README, "Reproducing the paper"): the paper's lr 2e-5 and batch 16 (2 x 4 per GPU on 2 GPUs), LoRA
# dropout 0.05, ~1 MP map images (the resolution config_<strategy>_ours.yaml trains RL at), the paper's
# appendix prompt, DeepSpeed ZeRO-2. Shared with the released setup: LoRA r16 / alpha 32 on every LM linear
# layer (vision frozen), 2 epochs, cosine with 10% warm-up, the loss on the answer only, the merged model.
#   accelerate launch --config_file recipes/accelerate_configs/zero2.yaml recipes/sft_citynav.py \
#       --config recipes/configs/Qwen2.5-VL-3B-Instruct/sft/config_citynav_ours.yaml --citynav_root /data/citynav
model_name_or_path: Qwen/Qwen2.5-VL-3B-Instruct
dtype: bfloat16
attn_implementation: flash_attention_2
use_peft: true
lora_r: 16
lora_alpha: 32
lora_dropout: 0.05
lora_scope: language_model_linear   # every LM linear layer, MLP included; the vision tower frozen
output_dir: outputs/Qwen2.5-VL-3B-Instruct/sft-ours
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
sft_loss: response
merge_adapter: true
max_pixels: 1003520
