"""Difficulty estimators: SA-DE (cross-modal attention heatmaps and Soft-IoU, for vision-language data) and the
pass rate of a model's own samples (``pass_rate.py``, for any data a reward function scores)."""

from .attention import AttentionProbe, QwenVLAdapter, VLMAdapter, adapter_for, capture_attention, layer_weights
from .callback import DifficultyCallback
from .pass_rate import score_pass_rate
from .scorer import DifficultyEstimator, Heatmap, score_dataset
from .soft_iou import difficulty, soft_iou

__all__ = [
    "AttentionProbe",
    "DifficultyCallback",
    "DifficultyEstimator",
    "Heatmap",
    "QwenVLAdapter",
    "VLMAdapter",
    "adapter_for",
    "capture_attention",
    "difficulty",
    "layer_weights",
    "score_dataset",
    "score_pass_rate",
    "soft_iou",
]
