# DeepSpeed ZeRO-3 (parameters sharded too). Closed-loop evaluation needs whole parameters: the recipe then
# saves the model and tells you to run recipes/eval_citynav.py on it.
compute_environment: LOCAL_MACHINE
distributed_type: DEEPSPEED
deepspeed_config:
  deepspeed_multinode_launcher: standard
  offload_optimizer_device: none
  offload_param_device: none
  zero3_init_flag: true
  zero3_save_16bit_model: true
  zero_stage: 3
num_machines: 1
num_processes: 2
machine_rank: 0
mixed_precision: bf16
main_training_function: main
rdzv_backend: static
same_network: true
use_cpu: false
