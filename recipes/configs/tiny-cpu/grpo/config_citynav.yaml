# The embedded default of recipes/grpo_citynav.py, on CPU in a few minutes, offline: a tiny Qwen2.5-VL built
# from a config (cached), warm-started by a short SFT on a synthetic mini-CityNav (cached too), then SA-GCS
# GRPO with the CityNav rewards, closed-loop evaluation beside the random and landmark baselines, and a report.
# Toy scale: it shows the pipeline learning, not the paper's numbers.
output_dir: outputs/tiny-cpu/grpo-citynav
use_cpu: true
bf16: false
seed: 0
# data
synth_maps: 2
synth_episodes: 60
synth_size_m: 100.0
max_pixels: 50176             # 224 x 224: 64 visual tokens
# the warm start (embedded default only)
tiny_warm_start_steps: 500
tiny_warm_start_learning_rate: 3.0e-3
# curriculum (SA-GCS)
curriculum: gaussian
curriculum_mu0: 0.0
curriculum_sigma: 0.3
curriculum_schedule: linear
curriculum_difficulty_scale: rank
# GRPO
max_steps: 30
per_device_train_batch_size: 8
num_generations: 4
max_completion_length: 160    # the warm start's answers are ~100 tokens
temperature: 0.6              # the tiny warm start writes the format reliably up to ~0.7, not at 1.0
learning_rate: 5.0e-5
beta: 0.0
logging_steps: 1
save_strategy: "no"
report_to: none
# closed loop after training
eval_splits: [val_seen, val_unseen]
eval_limit: 8
eval_max_new_tokens: 160
eval_baselines: [random, landmark]
reward_probe_rows: 32          # the same 32 prompts, 4 samples each, at each stage (paired change ± s.e.)
