"""Campaign throughput on a small CPU: one run using every core, or one run per core side by side.

A real-model efficacy campaign (``benchmarks/curriculum_efficacy.py``) is dozens of independent runs. On a CPU
each GRPO step of SmolLM2-135M-Instruct is small matrix work (32 sequences of ~64 tokens) and token-by-token
generation, which do not use two cores twice as well as one. This script measures the campaign's unit of work, a
GRPO-like step (sampling 4 prompts x 8 completions of 24 tokens with the KV cache, then one forward and backward
of the log-likelihood of the completions over the whole sequences), in two layouts on the same machine, in one
invocation and alternated:

- **together**: one process with ``--cores`` threads runs ``--steps`` steps;
- **apart**: ``--cores`` processes with one thread each run ``--steps`` steps each, at once.

It prints steps per minute of each layout and the ratio apart / together (above 1: side-by-side runs finish the
campaign sooner), and whether one thread and ``--cores`` threads give bit-identical gradients (if not, the
thread count is one more thing a run's floating-point path depends on, like the precision).

The step is a proxy (plain ``generate`` and a full-vocabulary loss, not TRL's trainer with its chunked log-probs,
held-out scoring and checkpoints): on the project's 2-core machine it measured 1.12x for two one-thread
processes, while the real-model campaign's own 10-step blocks ran at 0.81-1.18x with two copies (~0.98x over
four blocks; the machine's speed drifted by more than the effect). Use this to compare thread layouts quickly,
and check the trainer's own step times before changing a campaign.

    python benchmarks/parallel_runs.py [--cores 2] [--steps 3] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

PROMPTS = ("What is 48 + 7?", "What is 315 + 62?", "What is 4923 + 9208?", "What is 77 + 12?")


def load():
    from transformers import AutoModelForCausalLM, AutoTokenizer

    from trl_curriculum.pretrained import real_model_path

    path = real_model_path()
    tokenizer = AutoTokenizer.from_pretrained(path)
    tokenizer.padding_side = "left"
    model = AutoModelForCausalLM.from_pretrained(path)
    texts = [
        tokenizer.apply_chat_template([{"role": "user", "content": p}], tokenize=False, add_generation_prompt=True)
        for p in PROMPTS
    ]
    prompts = tokenizer(texts, return_tensors="pt", padding=True)
    return model, tokenizer, prompts


def sample(model, tokenizer, prompts, generations: int = 8, new_tokens: int = 24):
    """A step's completions: ``generations`` samples of each prompt, the prompts in front."""
    import torch

    model.eval()
    with torch.no_grad():
        return model.generate(
            **prompts,
            do_sample=True,
            max_new_tokens=new_tokens,
            num_return_sequences=generations,
            pad_token_id=tokenizer.pad_token_id,
        )


def backward(model, tokenizer, prompts, ids) -> list:
    """The training half of a step: forward and backward of the completions' log-likelihood; the gradients."""
    model.train()
    model.zero_grad(set_to_none=True)
    attention = (ids != tokenizer.pad_token_id).long()
    labels = ids.masked_fill(attention == 0, -100)
    labels[:, : prompts["input_ids"].shape[1]] = -100  # the completions' tokens only
    model(input_ids=ids, attention_mask=attention, labels=labels).loss.backward()
    return [p.grad for p in model.parameters() if p.grad is not None]


def step(model, tokenizer, prompts) -> list:
    """One GRPO-like step; returns the gradients."""
    return backward(model, tokenizer, prompts, sample(model, tokenizer, prompts))


def child(args) -> None:
    """One worker: load, warm up, signal ready, wait for the go file, time ``--steps`` steps, print JSON."""
    import torch

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    model, tokenizer, prompts = load()
    step(model, tokenizer, prompts)
    print("ready", flush=True)
    go = Path(args.go)
    while not go.exists():
        time.sleep(0.05)
    start = time.time()
    for _ in range(args.steps):
        step(model, tokenizer, prompts)
    print(json.dumps({"start": start, "end": time.time(), "steps": args.steps}), flush=True)


def layout(processes: int, threads: int, steps: int, workdir: Path, tag: str) -> float:
    """Steps per minute of ``processes`` workers with ``threads`` threads each, run at once."""
    go = workdir / f"go-{tag}"
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    workers = [
        subprocess.Popen(
            [sys.executable, __file__, "--child", "--threads", str(threads), "--steps", str(steps)]
            + ["--go", str(go), "--seed", str(i)],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        for i in range(processes)
    ]
    try:
        for w in workers:
            if w.stdout.readline().strip() != "ready":
                raise SystemExit(f"a worker failed to start (exit {w.wait()})")
        go.touch()
        reports = []
        for w in workers:
            out, _ = w.communicate()
            if w.returncode:
                raise SystemExit(f"a worker failed (exit {w.returncode})")
            reports.append(json.loads(out.strip().splitlines()[-1]))
    finally:  # no worker outlives a failed layout (a ready one would wait for its go file forever)
        for w in workers:
            if w.poll() is None:
                w.kill()
                w.wait()
    wall = max(r["end"] for r in reports) - min(r["start"] for r in reports)
    return 60 * sum(r["steps"] for r in reports) / wall


def thread_identity(cores: int) -> bool:
    """Whether one forward and backward of the same sampled batch gives bit-identical gradients at 1 and at
    ``cores`` threads."""
    import torch

    model, tokenizer, prompts = load()
    torch.manual_seed(0)
    ids = sample(model, tokenizer, prompts)
    grads = []
    for threads in (1, cores):
        torch.set_num_threads(threads)
        grads.append([g.clone() for g in backward(model, tokenizer, prompts, ids)])
    return all(torch.equal(a, b) for a, b in zip(*grads))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cores", type=int, default=os.cpu_count(), help="cores to share (default: all)")
    parser.add_argument("--steps", type=int, default=3, help="timed steps per worker and layout")
    parser.add_argument("--repeats", type=int, default=2, help="alternations of the two layouts")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--go", default="", help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child(args)
    if args.cores < 2:
        raise SystemExit(f"--cores {args.cores}: there is nothing to share below two cores.")
    print(f"SmolLM2-135M-Instruct, float32, a step = 4 prompts x 8 completions of 24 tokens; {args.cores} cores")
    ratios = []
    with tempfile.TemporaryDirectory() as workdir:
        for repeat in range(args.repeats):
            order = ("together", "apart") if repeat % 2 == 0 else ("apart", "together")
            rate = {}
            for name in order:
                processes, threads = (1, args.cores) if name == "together" else (args.cores, 1)
                rate[name] = layout(processes, threads, args.steps, Path(workdir), f"{repeat}-{name}")
            ratios.append(rate["apart"] / rate["together"])
            print(
                f"  repeat {repeat}: together (1 x {args.cores} threads) {rate['together']:.2f} steps/min, "
                f"apart ({args.cores} x 1 thread) {rate['apart']:.2f} steps/min",
                flush=True,
            )
    print(f"gradients bit-identical at 1 and {args.cores} threads: {thread_identity(args.cores)}")
    print(
        f"throughput apart / together: median {statistics.median(ratios):.2f}x "
        f"(range {min(ratios):.2f}-{max(ratios):.2f}, {args.repeats} repeats)"
    )


if __name__ == "__main__":
    main()
