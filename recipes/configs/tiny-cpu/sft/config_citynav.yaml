# The embedded default of recipes/sft_citynav.py: tiny random Qwen2.5-VL, synthetic mini-CityNav, CPU.
output_dir: outputs/tiny-cpu/sft-citynav
use_cpu: true
bf16: false
seed: 0
synth_maps: 2
synth_episodes: 30
synth_size_m: 100.0
max_pixels: 50176
max_steps: 10
per_device_train_batch_size: 4
learning_rate: 1.0e-3
max_length: null
logging_steps: 1
save_strategy: "no"
report_to: none
