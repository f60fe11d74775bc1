"""Parsing cost per completion of the worst shapes at 1 KB, 64 KB and 1 MB: linear, not quadratic.

    python benchmarks/parsing.py [--repeats 5]

For each shape it prints the time to parse one completion and its cost per kilobyte relative to the 1 KB
size (a linear parser stays near 1.0x; a quadratic one grows 64x and 1000x). The baseline row is the pattern
the parser used before (a digit run matched as ``\\d+\\.?\\d*`` and ``<think>(.*?)</think>``), timed on the same
machine at sizes it can still finish, and the last table is the three CityNav rewards on one batch, which parse
each completion once between them.
"""

from __future__ import annotations

import argparse
import re
import statistics
import time

from citynav import parsing
from citynav.rewards import citynav_reward_funcs

SIZES = {"1 KB": 1 << 10, "64 KB": 1 << 16, "1 MB": 1 << 20}
SHAPES = {
    "digit run in the answer": lambda n: '<answer>{"target_location": [' + "7" * n + "</answer>",
    "unclosed <think> repeated": lambda n: "<think>" * (n // 7),
    "the key repeated": lambda n: '"target_location": [' * (n // 20),
    "box with a digit run": lambda n: '<think>{"landmark_bbox": [1, 2, 3, ' + "9" * n,
    "whitespace run in a field": lambda n: '<answer>{"target_location": [' + " " * n + "1",
    "well-formed, long reasoning": lambda n: (
        "<think>" + "a" * n + '{"landmark_bbox": [1, 2, 3, 4]}</think><answer>{"target_location": [5, 6]}</answer>'
    ),
}
OLD_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
OLD_LOCATION = re.compile(
    rf"[\"']?target_location[\"']?\s*:\s*\[\s*({OLD_NUMBER})\s*,\s*({OLD_NUMBER})\s*\]", re.ASCII
)


def timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        parsing._recent.clear()
        parsing._recent_chars = 0
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| shape | " + " | ".join(SIZES) + " | cost per KB at 64 KB / 1 MB vs 1 KB |")
    print("|---|" + "---|" * (len(SIZES) + 1))
    for name, make in SHAPES.items():
        seconds = {
            size: timed(lambda t=make(n): parsing.parse_completion(t), args.repeats) for size, n in SIZES.items()
        }
        per_kb = {size: seconds[size] / (n / 1024) for size, n in SIZES.items()}
        cells = [f"{seconds[s] * 1e3:.3f} ms" for s in SIZES]
        ratios = f"{per_kb['64 KB'] / per_kb['1 KB']:.2f}x / {per_kb['1 MB'] / per_kb['1 KB']:.2f}x"
        print(f"| {name} | " + " | ".join(cells) + f" | {ratios} |")
    print("\nBaseline, the earlier patterns (digit run in the answer; unclosed <think>):")
    for n in (1024, 2048, 4096):
        digits = '<answer>{"target_location": [' + "7" * n + "</answer>"
        think = "<think>" * (n // 7)
        a = timed(lambda: OLD_LOCATION.search(digits), 1)
        b = timed(lambda: re.search(r"<think>(.*?)</think>", think * 16, re.DOTALL), 1)
        c = timed(lambda: parsing.parse_completion(digits), args.repeats)
        print(
            f"  n = {n}: old number pattern {a * 1e3:.1f} ms, old think pattern on {16 * len(think)} chars "
            f"{b * 1e3:.1f} ms; the parser now: {c * 1e3:.3f} ms ({a / c:.0f}x faster)"
        )
    funcs, _ = citynav_reward_funcs()
    batch = [SHAPES["well-formed, long reasoning"](2000 + i) for i in range(256)]
    columns = {
        "target_px": [[5.0, 6.0]] * 256,
        "metres_per_pixel": [0.1] * 256,
        "landmark_boxes_px": [[[1, 2, 3, 4]]] * 256,
    }
    once = timed(lambda: [f(batch, **columns) for f in funcs], args.repeats)
    single = timed(lambda: funcs[0](batch, **columns), args.repeats)
    print(
        f"\nThree rewards on a batch of 256 ~2 KB completions: {once * 1e3:.2f} ms; the first reward alone (which "
        f"parses) {single * 1e3:.2f} ms: the other two add {(once - single) / single:.2f}x of it."
    )


if __name__ == "__main__":
    main()
