"""Generation with vLLM against transformers, in the same process, on the real model (run in the vLLM environment:
``make vllm``, then ``.venv-vllm/bin/python benchmarks/vllm_generation.py``).

What the pass-rate scorer and GRPO do: N prompts x k sampled completions of up to T new tokens, at temperature 1.
Prints each backend's load time, generation time, completions and tokens per second, and the ratio; transformers
is timed first, then vLLM (its engine's build counts as its load time).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("VLLM_CPU_KVCACHE_SPACE", "2")
sys.path.insert(0, str(Path(__file__).parent))


def main():
    import sums_task
    import torch
    from transformers import AutoModelForCausalLM, AutoTokenizer

    from trl_curriculum.pretrained import real_model_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prompts", type=int, default=16)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--tokens", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    path = str(real_model_path())
    prompts = list(sums_task.sums_dataset(args.prompts // 4, seed=3)["prompt"])[: args.prompts]
    completions = args.prompts * args.samples

    start = time.perf_counter()
    tokenizer = AutoTokenizer.from_pretrained(path)
    tokenizer.padding_side = "left"
    model = AutoModelForCausalLM.from_pretrained(path, dtype=torch.float32).eval()
    hf_load = time.perf_counter() - start
    texts = [tokenizer.apply_chat_template(p, add_generation_prompt=True, tokenize=False) for p in prompts]
    enc = tokenizer(texts, return_tensors="pt", padding=True, add_special_tokens=False)
    hf_times, hf_tokens = [], 0
    for _ in range(args.repeats):
        start = time.perf_counter()
        with torch.no_grad():
            out = model.generate(
                **enc,
                max_new_tokens=args.tokens,
                do_sample=True,
                temperature=1.0,
                top_k=0,
                num_return_sequences=args.samples,
                pad_token_id=tokenizer.pad_token_id,
            )
        hf_times.append(time.perf_counter() - start)
        new = out[:, enc["input_ids"].shape[1] :]
        hf_tokens = int((new != tokenizer.pad_token_id).sum())
    del model

    from vllm import LLM, SamplingParams

    start = time.perf_counter()
    llm = LLM(model=path, dtype="float32", max_model_len=512, enforce_eager=True)
    vllm_load = time.perf_counter() - start
    params = SamplingParams(n=args.samples, max_tokens=args.tokens, temperature=1.0)
    vllm_times, vllm_tokens = [], 0
    for _ in range(args.repeats):
        start = time.perf_counter()
        outputs = llm.chat(prompts, params, use_tqdm=False)
        vllm_times.append(time.perf_counter() - start)
        vllm_tokens = sum(len(c.token_ids) for o in outputs for c in o.outputs)

    hf, vl = min(hf_times), min(vllm_times)
    print(
        f"{args.prompts} prompts x {args.samples} samples x <= {args.tokens} new tokens, temperature 1 "
        f"(best of {args.repeats})"
    )
    print(f"{'backend':>12} {'load s':>8} {'generate s':>11} {'completions/s':>14} {'tokens/s':>9}")
    print(f"{'transformers':>12} {hf_load:>8.1f} {hf:>11.2f} {completions / hf:>14.1f} {hf_tokens / hf:>9.1f}")
    print(f"{'vllm':>12} {vllm_load:>8.1f} {vl:>11.2f} {completions / vl:>14.1f} {vllm_tokens / vl:>9.1f}")
    print(f"vllm generates {hf / vl:.2f}x as fast (its engine takes {vllm_load / hf_load:.0f}x as long to load)")


if __name__ == "__main__":
    main()
