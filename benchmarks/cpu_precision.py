"""bf16 autocast against float32 on this CPU: what TRL's default precision costs where there is no GPU.

TRL's configs turn ``bf16`` on unless ``fp16`` is asked for, and on a CPU that autocasts every matrix product to
bfloat16. Where oneDNN has native bfloat16 kernels (AVX-512 and newer) that is cheap; on an AVX2-only CPU its
products take a slow path. This script times, in one process and alternating the two precisions, a linear
layer of SmolLM2-135M's MLP shape (576 -> 1536) and SmolLM2-135M's architecture cut to two decoder layers (its
widths and vocabulary, random weights), forward and backward, and prints the median time ratio bf16 / float32
with what oneDNN reports of the CPU.

    python benchmarks/cpu_precision.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch  # noqa: E402

from trl_curriculum.precision import cpu_has_native_bf16  # noqa: E402


def linear_seconds(bf16: bool, tokens: int = 32 * 64) -> float:
    layer = torch.nn.Linear(576, 1536)
    x = torch.randn(tokens, 576, requires_grad=True)
    start = time.perf_counter()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        y = layer(x)
    y.float().sum().backward()
    return time.perf_counter() - start


def model_seconds(bf16: bool, layers: int = 2, batch: int = 8, tokens: int = 64) -> float:
    """Forward and backward of SmolLM2-135M's architecture cut to ``layers`` decoder layers (its widths, its
    vocabulary; random weights built from the config, no download) on ``batch`` x ``tokens``."""
    from transformers import LlamaConfig, LlamaForCausalLM

    torch.manual_seed(0)
    config = LlamaConfig(
        vocab_size=49152,
        hidden_size=576,
        intermediate_size=1536,
        num_hidden_layers=layers,
        num_attention_heads=9,
        num_key_value_heads=3,
        tie_word_embeddings=True,
    )
    model = LlamaForCausalLM(config)
    ids = torch.randint(0, config.vocab_size, (batch, tokens))
    start = time.perf_counter()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        loss = model(input_ids=ids, labels=ids).loss
    loss.backward()
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        f"CPU: {torch.backends.cpu.get_cpu_capability()}, oneDNN native bfloat16: {cpu_has_native_bf16()}, "
        f"{torch.get_num_threads()} threads"
    )
    measures = (("linear 576->1536", linear_seconds), ("SmolLM2 shape, 2 layers, 8 x 64 tokens", model_seconds))
    for name, measure in measures:
        measure(False), measure(True)  # warm-up
        ratios = []
        for repeat in range(args.repeats):
            order = (False, True) if repeat % 2 == 0 else (True, False)
            seconds = {bf16: measure(bf16) for bf16 in order}
            ratios.append(seconds[True] / seconds[False])
        print(
            f"{name}: bf16 / float32 time, median {statistics.median(ratios):.2f}x "
            f"(range {min(ratios):.2f}-{max(ratios):.2f}, {args.repeats} repeats)"
        )


if __name__ == "__main__":
    main()
