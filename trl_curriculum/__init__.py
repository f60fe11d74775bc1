"""trl-curriculum: curriculum sampling (SA-GCS, adaptive and baselines) inside TRL's GRPO and RLOO trainers."""

from .config import CurriculumArguments, CurriculumGRPOConfig, CurriculumRLOOConfig
from .layout import ChunkLayout
from .samplers import (
    AdaptiveCurriculumSampler,
    ChunkDraw,
    CurriculumSampler,
    GaussianCurriculumSampler,
    NaiveCurriculumSampler,
    UniformSampler,
)
from .trainer import CurriculumGRPOTrainer, CurriculumRLOOTrainer

__version__ = "0.1.0"

__all__ = [
    "AdaptiveCurriculumSampler",
    "ChunkDraw",
    "ChunkLayout",
    "CurriculumArguments",
    "CurriculumGRPOConfig",
    "CurriculumGRPOTrainer",
    "CurriculumRLOOConfig",
    "CurriculumRLOOTrainer",
    "CurriculumSampler",
    "GaussianCurriculumSampler",
    "NaiveCurriculumSampler",
    "UniformSampler",
]
