"""SA-DE's attention probe against a plain sdpa forward and against eager + output_attentions.

A model of Qwen2.5-VL's architecture with random weights (M-RoPE, GQA, windowed vision tower), one map image of
~1,300 visual tokens and ~100 text tokens. Three ways to run the same forward:

- ``sdpa``: the plain forward (the baseline, 1.00x);
- ``probe``: the same forward inside ``capture_attention`` (selected query rows, every layer);
- ``eager``: eager attention with ``output_attentions=True`` (every layer's L x L kept).

Time: median of ``--repeats`` forwards per mode, interleaved, in this process. Peak memory: each mode in a
fresh subprocess, the kernel's peak-RSS counter reset after setup (``/proc/self/clear_refs``) and one cold forward
run, so the figure is what the forward itself adds. Then scoring throughput of ``score_dataset`` on 200 synthetic
CityNav rows with
the tiny offline model.

    python benchmarks/attention_probe.py [--hidden 1024 --layers 16 --repeats 3]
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

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from PIL import Image  # noqa: E402

DESCRIPTION = (
    "the white car parked in the square-shaped parking area at the left side of the St Teresa of the Child "
    "Jesus catholic church along the road named Wellington Road, next to a red building with a gray roof"
)


def build(hidden: int, layers: int):
    from citynav.prompt import tokenizer_corpus
    from trl_curriculum.offline import build_tokenizer, build_vl_model, build_vl_processor

    tokenizer = build_tokenizer(tokenizer_corpus() + [DESCRIPTION], vocab_size=1024)
    processor = build_vl_processor(tokenizer, max_image_tokens=1300)
    model = build_vl_model(
        tokenizer,
        hidden_size=hidden,
        num_layers=layers,
        num_heads=16,
        num_kv_heads=4,
        intermediate_size=int(hidden * 2.75),
        vision_depth=4,
        vision_hidden_size=256,
    ).eval()
    return model, processor


def inputs_for(model, processor):
    from trl_curriculum.difficulty import DifficultyEstimator
    from trl_curriculum.difficulty.scorer import as_messages

    image = Image.fromarray((np.random.default_rng(0).random((1008, 1008, 3)) * 255).astype("uint8"))
    text = " ".join([DESCRIPTION] * 2)
    messages = [as_messages([{"role": "user", "content": text}])]
    inputs, probe, grids, queries, _ = DifficultyEstimator(model, processor)._inputs(messages, [image], ["white car"])
    image_tokens = grids[0][0] * grids[0][1]
    return inputs, probe, image_tokens, inputs["input_ids"].shape[1] - image_tokens


def forward(mode, model, inputs, probe):
    from trl_curriculum.difficulty import capture_attention

    config = model.config.text_config
    with torch.no_grad():
        if mode == "sdpa":
            model.model(**inputs)
        elif mode == "probe":
            with capture_attention(model, probe):
                model.model(**inputs)
        else:
            config._attn_implementation = "eager"
            try:
                model.model(**inputs, output_attentions=True)
            finally:
                config._attn_implementation = "sdpa"


def peak_rss_mb_child(mode, hidden, layers):
    torch.manual_seed(0)
    model, processor = build(hidden, layers)
    inputs, probe, _, _ = inputs_for(model, processor)
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # reset the peak-RSS counter: measure the forward alone
    base = _status_kb("VmRSS")
    forward(mode, model, inputs, probe)
    print(json.dumps({"peak_mb": (_status_kb("VmHWM") - base) / 1024}))


def _status_kb(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise KeyError(key)


def scoring_throughput(rows: int = 200) -> float:
    from citynav.build import build_dataset
    from citynav.data import CityNav
    from citynav.prompt import tokenizer_corpus
    from citynav.synth import synthesize
    from trl_curriculum.difficulty import DifficultyEstimator, score_dataset
    from trl_curriculum.offline import tiny_vl

    with tempfile.TemporaryDirectory() as tmp:
        root = synthesize(tmp + "/city", num_maps=2, episodes_per_map=rows // 2 + 60, size_m=120.0)
        dataset = build_dataset(CityNav(root), "train_seen", max_pixels=224 * 224, limit=rows)
        model, processor, _ = tiny_vl(tokenizer_corpus(), cache_dir=tmp + "/model", max_image_tokens=64)
        estimator = DifficultyEstimator(model.eval(), processor)
        start = time.perf_counter()
        score_dataset(estimator, dataset, batch_size=8, show_progress=False)
        return len(dataset) / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hidden", type=int, default=1024)
    parser.add_argument("--layers", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--memory-runs", type=int, default=3, help="fresh processes per mode for peak memory")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return peak_rss_mb_child(args.child, args.hidden, args.layers)

    torch.manual_seed(0)
    model, processor = build(args.hidden, args.layers)
    inputs, probe, image_tokens, text_tokens = inputs_for(model, processor)
    params = sum(p.numel() for p in model.parameters()) / 1e6
    print(
        f"model: Qwen2.5-VL architecture, {params:.0f}M parameters (text {args.layers} layers x {args.hidden}), "
        f"{image_tokens} image tokens + {text_tokens} text tokens, {torch.get_num_threads()} threads"
    )
    modes = ("sdpa", "probe", "eager")
    forward("sdpa", model, inputs, probe)
    times = {m: [] for m in modes}
    for _ in range(args.repeats):
        for mode in modes:
            start = time.perf_counter()
            forward(mode, model, inputs, probe)
            times[mode].append(time.perf_counter() - start)
    captured = probe.stacked()
    memory = {m: [] for m in modes}
    for _ in range(args.memory_runs):  # peak RSS is allocator-noisy: the median of fresh processes
        for mode in modes:
            out = subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--child",
                    mode,
                    "--hidden",
                    str(args.hidden),
                    "--layers",
                    str(args.layers),
                ],
                capture_output=True,
                text=True,
                check=True,
            )
            memory[mode].append(json.loads(out.stdout.strip().splitlines()[-1])["peak_mb"])
    memory = {m: statistics.median(v) for m, v in memory.items()}
    base_t, base_m = statistics.median(times["sdpa"]), memory["sdpa"]
    print(f"{'mode':>6} {'time s':>8} {'x sdpa':>7} {'peak +MiB':>10} {'x sdpa':>7}")
    for mode in modes:
        t = statistics.median(times[mode])
        print(f"{mode:>6} {t:>8.2f} {t / base_t:>7.2f} {memory[mode]:>10.0f} {memory[mode] / base_m:>7.2f}")
    heads, queries = model.config.text_config.num_attention_heads, int(probe.query_valid.sum())
    transient = heads * queries * (image_tokens + text_tokens) * 4 * 2 / 2**20
    print(
        f"probe's own tensors: {transient:.2f} MiB transient per layer (scores + probabilities, {queries} queries), "
        f"{captured.numel() * 4 / 1024:.0f} KiB kept ({tuple(captured.shape)}) vs eager's "
        f"{args.layers * 16 * (image_tokens + text_tokens) ** 2 * 4 / 2**20:.0f} MiB of L x L probabilities"
    )
    print(f"scoring throughput (tiny model, 200 synthetic rows, batch 8): {scoring_throughput():.1f} samples/s")


if __name__ == "__main__":
    main()
