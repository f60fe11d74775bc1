"""The Semantic-Aware Difficulty Estimator (SA-DE): cross-modal attention heatmaps and Soft-IoU difficulties."""

from .attention import AttentionProbe, QwenVLAdapter, VLMAdapter, adapter_for, capture_attention, layer_weights
from .callback import DifficultyCallback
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
    "soft_iou",
]
