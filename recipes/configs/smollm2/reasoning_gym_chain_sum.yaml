# SmolLM2-135M-Instruct on reasoning-gym's chain_sum, SA-GCS over the task's own levels (1 to 4 digits, 2 terms).
# Pass --model_name_or_path $(trl-curriculum real-model). About 15 s a step on 2 CPU cores (measured under bf16
# on a CPU with native bfloat16); a GPU: --use_cpu false --bf16 true.
output_dir: outputs/smollm2/grpo-reasoning-gym-chain-sum
use_cpu: true
bf16: false                   # float32: TRL's bf16 default is tens of times slower on a CPU without native bfloat16
gradient_checkpointing: false # TRL's default recomputes each layer in the backward: no memory to save here, 0.84x the time
tasks: ["chain_sum:num_digits=0-3"]
per_level: 50
held_out_per_level: 20
curriculum: gaussian
curriculum_mu0: 0.0
curriculum_sigma: 0.3
max_steps: 100
per_device_train_batch_size: 32
num_generations: 8
max_completion_length: 32
temperature: 1.0
learning_rate: 1.0e-5
lr_scheduler_type: constant
beta: 0.0
logging_steps: 10
save_strategy: steps
save_steps: 50
report_to: none
seed: 0
