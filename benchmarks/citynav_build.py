"""Build + render time per episode for synthetic CityNav episodes, full scale vs a downscaled budget,
and the memory held by the raster cache.

    python benchmarks/citynav_build.py [--episodes 1000 --maps 10]

Times are per episode for ``citynav.build.build_dataset`` end to end (render the map image at the start pose,
make the row, encode the PNG into the Arrow file), after the rasters are cached. Ratios are against the
downscaled build measured in the same process.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from citynav.build import build_dataset
from citynav.data import CityNav
from citynav.synth import synthesize


def per_episode_s(data, split, episodes, **scale) -> float:
    start = time.perf_counter()
    dataset = build_dataset(data, split, limit=episodes, **scale)
    assert len(dataset) == episodes
    return (time.perf_counter() - start) / episodes


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--maps", type=int, default=10)
    parser.add_argument("--size-m", type=float, default=160.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        # every map seen: all episodes land in train_seen / val_seen; 1.25x so train_seen holds enough
        per_map = int(args.episodes * 1.25 / args.maps) + 1
        root = synthesize(tmp + "/city", num_maps=args.maps + 1, episodes_per_map=per_map, size_m=args.size_m)
        synth_s = time.perf_counter() - start
        data = CityNav(root)
        episodes = min(args.episodes, len(data.episodes("train_seen")))
        for name in data.maps:
            if name.startswith("synthtown"):
                data.rgb(name)
        budget = 512 * 512
        small = per_episode_s(data, "train_seen", episodes, max_pixels=budget)
        full = per_episode_s(data, "train_seen", episodes, max_pixels=None)
        cache_mb = data.cached_raster_bytes / 2**20
        cached = sum(1 for key in data._rasters if key[1] == "png")
    size_px = int(args.size_m * 10)
    print(f"{episodes} episodes on {args.maps + 1} synthetic {args.size_m:.0f} m maps (synth took {synth_s:.1f} s)")
    print(f"downscaled ({budget} px budget):  {small * 1e3:7.1f} ms/episode  1.00x")
    print(f"full scale ({size_px}x{size_px} px, 10 px/m): {full * 1e3:7.1f} ms/episode  {full / small:.2f}x")
    print(f"raster cache: {cache_mb:.1f} MiB for {cached} RGB rasters ({cache_mb / max(cached, 1):.1f} MiB each)")


if __name__ == "__main__":
    main()
