# The reasoning-gym recipe's embedded default: a tiny random model on chain_sum's first two digit levels, on CPU.
# A random tiny model's rewards check the pipeline, not the method.
output_dir: outputs/tiny-cpu/grpo-reasoning-gym
use_cpu: true
bf16: false
tasks: ["chain_sum:num_digits=0-1"]
per_level: 16
held_out_per_level: 4
curriculum: gaussian
curriculum_mu0: 0.0
curriculum_sigma: 0.3
max_steps: 10
per_device_train_batch_size: 8
num_generations: 4
max_completion_length: 8
learning_rate: 1.0e-4
logging_steps: 5
save_strategy: "no"
report_to: none
seed: 0
