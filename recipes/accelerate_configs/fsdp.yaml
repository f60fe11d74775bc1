# FSDP2 with full sharding of the decoder layers (Qwen2.5-VL's language and vision blocks).
compute_environment: LOCAL_MACHINE
distributed_type: FSDP
fsdp_config:
  fsdp_version: 2
  fsdp_auto_wrap_policy: TRANSFORMER_BASED_WRAP
  fsdp_transformer_layer_cls_to_wrap: Qwen2_5_VLDecoderLayer,Qwen2_5_VLVisionBlock
  fsdp_cpu_ram_efficient_loading: true
  fsdp_offload_params: false
  fsdp_reshard_after_forward: true
  fsdp_state_dict_type: SHARDED_STATE_DICT
  fsdp_activation_checkpointing: false
num_machines: 1
num_processes: 2
machine_rank: 0
mixed_precision: bf16
main_training_function: main
rdzv_backend: static
same_network: true
use_cpu: false
