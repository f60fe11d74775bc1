"""Closed-loop episodes per second with the oracle policy on the synthetic city (one core), and reward
throughput (completions per second) of the three CityNav rewards.

    python benchmarks/closed_loop.py [--episodes 200 --max-pixels 1048576]

The loop must never be the bottleneck next to a model (target: > 50 episodes/s on one core). Each episode is
2 queries: render the map at the current pose, parse, plan, fly. The baseline row is the oracle policy itself
(answering costs nothing), so the ratio column is what rendering + planning cost per query relative to a
parse-only pass.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402

from citynav.data import CityNav  # noqa: E402
from citynav.evaluate import OraclePolicy, evaluate  # noqa: E402
from citynav.parsing import parse_completion  # noqa: E402
from citynav.rewards import citynav_reward_funcs  # noqa: E402
from citynav.synth import synthesize  # noqa: E402

cv2.setNumThreads(1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--max-pixels", type=int, default=1024 * 1024)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = synthesize(tmp, num_maps=2, episodes_per_map=args.episodes)
        data = CityNav(root)
        split = "val_unseen"
        episodes = len(data.episodes(split))
        evaluate(data, split, OraclePolicy(), max_pixels=args.max_pixels, limit=8)  # load and scale rasters once
        start = time.perf_counter()
        evaluation = evaluate(data, split, OraclePolicy(), max_pixels=args.max_pixels)
        loop_s = time.perf_counter() - start
        completions = [c for r in evaluation.results for c in r.completions]
        start = time.perf_counter()
        for c in completions:
            parse_completion(c)
        parse_s = time.perf_counter() - start

    n = len(completions)
    funcs, _ = citynav_reward_funcs()
    columns = {
        "target_px": [[100.0, 100.0]] * n,
        "metres_per_pixel": [0.1] * n,
        "landmark_boxes_px": [[[10.0, 20.0, 30.0, 40.0]]] * n,
    }
    start = time.perf_counter()
    for func in funcs:
        func(completions, **columns)
    reward_s = time.perf_counter() - start
    print(f"closed loop, oracle, {episodes} episodes x 2 queries at max_pixels={args.max_pixels}, 1 thread:")
    print(
        f"  {episodes / loop_s:8.1f} episodes/s  ({loop_s / episodes * 1e3:.2f} ms/episode; "
        f"SR {evaluation.summary['overall']['SR']:.1f}%)"
    )
    print(
        f"  parse only: {n / parse_s:10.0f} completions/s  -> loop costs {loop_s / parse_s:.0f}x parsing the same "
        "completions"
    )
    print(f"rewards (goal + landmark IoU + format), {n} completions: {n / reward_s:8.0f} completions/s")


if __name__ == "__main__":
    main()
