"""Regenerate the README's pictures (offline, CPU, ~30 s): a rendered map, an SA-DE heatmap overlay, the
sampling drift of SA-GCS over a run, and what sigma 0.3 means on raw SA-DE scores vs on their ranks.

    python docs/make_figures.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from citynav.build import build_dataset
from citynav.data import CityNav
from citynav.prompt import tokenizer_corpus
from citynav.render import render_episode
from citynav.synth import synthesize
from trl_curriculum.difficulty import DifficultyEstimator
from trl_curriculum.difficulty.scorer import mask_from, overlay
from trl_curriculum.offline import tiny_vl
from trl_curriculum.plots import (
    plot_difficulty_distribution,
    plot_sampling_drift,
    plot_scale_comparison,
    scheduled_mus,
)
from trl_curriculum.scales import scale_difficulties

OUT = Path(__file__).parent / "images"


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        root = synthesize(tmp + "/city", num_maps=2, episodes_per_map=150, size_m=160.0)
        data = CityNav(root)
        episode = data.episodes("train_seen")[3]
        rendered = render_episode(data, episode, max_pixels=512 * 512)
        cv2.imwrite(str(OUT / "map_render.png"), cv2.cvtColor(rendered.image, cv2.COLOR_RGB2BGR))
        print(f"map_render.png: {episode.description}")

        row = build_dataset(data, "train_seen", max_pixels=448 * 448, limit=4)[3]
        model, processor, _ = tiny_vl(tokenizer_corpus(), cache_dir=tmp + "/model", max_image_tokens=256)
        heat = DifficultyEstimator(model.eval(), processor).heatmaps(
            [row["prompt"]], [row["image"]], [row["target_phrase"]]
        )[0]
        mask = mask_from(row["target_polygon_px"], row["image"].size)
        cv2.imwrite(
            str(OUT / "attention_overlay.png"),
            cv2.cvtColor(overlay(row["image"], heat.values, mask), cv2.COLOR_RGB2BGR),
        )

        scores = [e.extra["synth_difficulty"]["score"] for e in data.episodes("train_seen")]
        plot_difficulty_distribution(
            scores, OUT / "difficulty_distribution.png", title="Synthetic difficulty (train_seen)"
        )
        plot_sampling_drift(
            scale_difficulties(np.array(scores), "rank"),
            scheduled_mus(2000, 0.0),
            0.3,
            OUT / "sampling_drift.png",
            title="SA-GCS sampling over 2,000 steps (mu0 0, sigma 0.3)",
        )
    # raw SA-DE scores as attention gives them: clustered just below 1 (the released code's example: 0.998)
    raw = 1.0 - np.random.default_rng(0).beta(2.0, 400.0, size=5000)
    plot_scale_comparison(raw, 0.3, OUT / "scale_comparison.png")
    print(f"Wrote figures to {OUT}")


if __name__ == "__main__":
    main()
