"""Soft-IoU and the Semantic-Aware difficulty (the paper's "Difficulty Score Computation").

    IoU_soft = sum(H * M) / (sum(H) + sum(M) - sum(H * M)),    difficulty = 1 - IoU_soft,

with H in [0, 1] the attention heatmap and M in {0, 1} the target mask, summed over the last two (image)
axes, for numpy arrays and torch tensors alike. When both are empty the overlap is undefined; it is taken as
0 (no evidence of alignment), so the difficulty is 1, never NaN.
"""

from __future__ import annotations

import numpy as np
import torch


def soft_iou(heatmap, mask):
    """Soft-IoU of a heatmap and a mask of the same ``(..., H, W)`` shape (numpy or torch)."""
    if heatmap.shape != mask.shape:
        raise ValueError(f"heatmap {tuple(heatmap.shape)} and mask {tuple(mask.shape)} must have the same shape.")
    if isinstance(heatmap, torch.Tensor) or isinstance(mask, torch.Tensor):
        h = torch.as_tensor(heatmap, dtype=torch.float64)
        m = torch.as_tensor(mask, dtype=torch.float64, device=h.device)
        overlap = (h * m).sum(dim=(-2, -1))
        union = h.sum(dim=(-2, -1)) + m.sum(dim=(-2, -1)) - overlap
        return torch.where(union > 0, overlap / union.clamp_min(1e-12), torch.zeros_like(union))
    h = np.asarray(heatmap, dtype=np.float64)
    m = np.asarray(mask, dtype=np.float64)
    overlap = (h * m).sum(axis=(-2, -1))
    union = h.sum(axis=(-2, -1)) + m.sum(axis=(-2, -1)) - overlap
    return np.where(union > 0, overlap / np.where(union > 0, union, 1.0), 0.0)


def difficulty(heatmap, mask):
    """``1 - soft_iou(heatmap, mask)``: near 0 when attention sits on the target, near 1 when it misses."""
    return 1.0 - soft_iou(heatmap, mask)
