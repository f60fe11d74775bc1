"""Gradient checkpointing on a small model on a CPU: what TRL's default costs, and that turning it off changes nothing.

TRL 1.20's ``GRPOConfig`` turns ``gradient_checkpointing`` on by default: each decoder layer's activations are
dropped after the forward and recomputed in the backward, trading compute for memory. A 135M-parameter model on
32 sequences of 64 tokens needs no such trade. This script times, in one process and alternating the two,
SmolLM2-135M-Instruct's forward and backward (a GRPO step's training part) with checkpointing on and off, and
checks that the two give bit-identical gradients (no dropout: the recomputed forward is the same arithmetic), so
a run with it off is the same run, only faster. Prints the median time ratio off / on.

    python benchmarks/gradient_checkpointing.py [--repeats 3] [--layers 30] [--bf16]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch  # noqa: E402


def load(layers: int):
    """SmolLM2-135M-Instruct's first ``layers`` decoder layers (all 30 by default), float32, in training mode."""
    from transformers import AutoModelForCausalLM

    from trl_curriculum.pretrained import real_model_path

    model = AutoModelForCausalLM.from_pretrained(real_model_path(), num_hidden_layers=layers, dtype=torch.float32)
    model.config.use_cache = False
    return model.train()


def step_seconds(model, ids: torch.Tensor, checkpointing: bool, bf16: bool) -> tuple[float, list[torch.Tensor]]:
    """One forward and backward of the language-model loss on ``ids`` (under bf16 autocast with ``bf16``, as TRL's
    default trains); its time and the gradients."""
    if checkpointing:  # transformers' default since 5.0, as TRL's trainer enables it: non-reentrant
        model.activation_checkpointing_enable()
    else:
        model.activation_checkpointing_disable()
    model.zero_grad(set_to_none=True)
    start = time.perf_counter()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        loss = model(input_ids=ids, labels=ids).loss
    loss.backward()
    seconds = time.perf_counter() - start
    return seconds, [p.grad.clone() for p in model.parameters() if p.grad is not None]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--layers", type=int, default=30, help="decoder layers kept (SmolLM2-135M has 30)")
    parser.add_argument("--sequences", type=int, default=32, help="a step's completions (4 prompts x 8)")
    parser.add_argument("--tokens", type=int, default=64, help="prompt and completion tokens per sequence")
    parser.add_argument("--bf16", action="store_true", help="under bf16 autocast (TRL's default precision)")
    args = parser.parse_args()
    torch.manual_seed(0)
    model = load(args.layers)
    ids = torch.randint(0, model.config.vocab_size, (args.sequences, args.tokens))
    precision = "bf16 autocast" if args.bf16 else "float32"
    threads = torch.get_num_threads()
    print(f"{args.layers} layers, {args.sequences} x {args.tokens} tokens, {precision}, {threads} threads")
    _, grads_on = step_seconds(model, ids, True, args.bf16)  # warm-up, and the reference gradients
    _, grads_off = step_seconds(model, ids, False, args.bf16)
    identical = len(grads_on) == len(grads_off) and all(torch.equal(a, b) for a, b in zip(grads_on, grads_off))
    ratios = []
    for repeat in range(args.repeats):
        order = (True, False) if repeat % 2 == 0 else (False, True)
        seconds = {on: step_seconds(model, ids, on, args.bf16)[0] for on in order}
        ratios.append(seconds[False] / seconds[True])
        print(f"  repeat {repeat}: on {seconds[True]:.1f} s, off {seconds[False]:.1f} s", flush=True)
    print(f"gradients bit-identical with checkpointing on and off: {identical}")
    print(
        f"forward + backward, checkpointing off / on: median {statistics.median(ratios):.2f}x "
        f"(range {min(ratios):.2f}-{max(ratios):.2f}, {args.repeats} repeats)"
    )


if __name__ == "__main__":
    main()
