"""The precision a CPU run trains in. TRL's configs turn ``bf16`` on unless ``fp16`` is asked for, and on a CPU
that autocasts every matrix product to bfloat16: cheap where oneDNN has native bfloat16 kernels (AVX-512 and
newer), but on an AVX2-only CPU those products take a slow path (``benchmarks/cpu_precision.py`` on one such
machine: a linear layer of SmolLM2's MLP shape 16.8x slower than in float32, its architecture cut to two layers
52.6x). Nothing is changed for the user; the trainer says so once, naming the flag."""

from __future__ import annotations

import logging

logger = logging.getLogger(__name__)

_warned = False


def cpu_has_native_bf16() -> bool:
    """Whether oneDNN, which runs PyTorch's CPU matrix products, has native bfloat16 kernels on this CPU."""
    import torch

    if not torch.backends.mkldnn.is_available():
        return False
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):  # an older or differently built torch: no such probe
        return False


def warn_slow_cpu_bf16(args) -> bool:
    """Warns (once per process) when ``args`` train in bf16 on a CPU without native bfloat16; returns whether
    it applies. ``args``: a TRL/transformers ``TrainingArguments``."""
    global _warned
    if not getattr(args, "bf16", False) or args.device.type != "cpu" or cpu_has_native_bf16():
        return False
    if not _warned:
        _warned = True
        logger.warning(
            "bf16 is on (TRL's default) and training runs on a CPU without native bfloat16 kernels: its matrix "
            "products take a slow path, tens of times slower than float32 on such CPUs (benchmarks/cpu_precision.py "
            "measures this one). Pass --bf16 false (bf16=False) to train in float32."
        )
    return True
