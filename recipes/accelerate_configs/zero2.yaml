# DeepSpeed ZeRO-2 (optimizer state and gradients sharded): FlightGPT's and the paper's setting.
compute_environment: LOCAL_MACHINE
distributed_type: DEEPSPEED
deepspeed_config:
  deepspeed_multinode_launcher: standard
  offload_optimizer_device: none
  offload_param_device: none
  zero3_init_flag: false
  zero_stage: 2
num_machines: 1
num_processes: 2
machine_rank: 0
mixed_precision: bf16
main_training_function: main
rdzv_backend: static
same_network: true
use_cpu: false
