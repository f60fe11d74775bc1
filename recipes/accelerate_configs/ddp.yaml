# Plain data parallel on the GPUs of one machine.
compute_environment: LOCAL_MACHINE
distributed_type: MULTI_GPU
num_machines: 1
num_processes: 2
machine_rank: 0
mixed_precision: bf16
gpu_ids: all
main_training_function: main
rdzv_backend: static
same_network: true
use_cpu: false
