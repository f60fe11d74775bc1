# The embedded default of recipes/grpo_citynav.py: a tiny random Qwen2.5-VL (built offline, cached) on a
# synthetic mini-CityNav, on CPU in a few minutes. Its metrics check the pipeline, not the method.
output_dir: outputs/tiny-cpu/grpo-citynav
use_cpu: true
bf16: false
seed: 0
# data
synth_maps: 2
synth_episodes: 30
synth_size_m: 100.0
max_pixels: 50176             # 224 x 224: 64 visual tokens
# curriculum (SA-GCS)
curriculum: gaussian
curriculum_mu0: 0.0
curriculum_sigma: 0.3
curriculum_schedule: linear
curriculum_difficulty_scale: rank
# GRPO
max_steps: 12
per_device_train_batch_size: 4
num_generations: 2
max_completion_length: 32
learning_rate: 1.0e-4
beta: 0.0
logging_steps: 1
save_strategy: "no"
report_to: none
# closed loop after training
eval_splits: [val_seen, val_unseen]
eval_limit: 8
eval_max_new_tokens: 32
