"""Text-to-image attention of selected query tokens, captured inside the model as users load it.

``output_attentions`` needs eager attention and keeps every layer's L x L probabilities (gigabytes for a 7B
model at 1,500 tokens); with sdpa or flash attention it silently returns nothing. Instead, while a
``capture_attention`` block is active, the text decoder's attention function is wrapped: the wrapped function
(the model's own sdpa, flash or eager) still computes the layer's output, and the wrapper takes the
post-RoPE queries of the selected positions only, scores them against all keys with the causal + padding mask
rebuilt from the 2-D attention mask (whatever mask format the original implementation uses), softmaxes in float32
and keeps the image-key columns, averaged over heads (grouped-query heads included) and over the selected
queries: ``(batch, image tokens)`` per layer, never ``L x L``.

Traps handled here: the custom name must be registered for masks too (``AttentionMaskInterface``) or the model
builds no mask; Qwen2-VL's M-RoPE positions need ``mm_token_type_ids`` from the processor; padding is on the
left for batches; only the text decoder is wrapped (the vision tower keeps its implementation).

A ``VLMAdapter`` says where a family keeps these things; ``QwenVLAdapter`` serves Qwen2-VL and Qwen2.5-VL.
Another family is one new adapter subclass.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import torch
from transformers.masking_utils import ALL_MASK_ATTENTION_FUNCTIONS
from transformers.modeling_utils import ALL_ATTENTION_FUNCTIONS

LAYER_FUSIONS = ("linear", "uniform", "last_k", "single")


class VLMAdapter:
    """Where a vision-language family keeps what the probe needs. Subclass for a new family."""

    model_types: tuple[str, ...] = ()

    @classmethod
    def matches(cls, model) -> bool:
        return getattr(model.config, "model_type", None) in cls.model_types

    def text_config(self, model):
        """The config whose ``_attn_implementation`` the text decoder reads."""
        raise NotImplementedError

    def eager_attention(self, model):
        """The family's eager attention function (the fallback of ``get_interface``)."""
        raise NotImplementedError

    def decoder(self, model):
        """The module to call for a forward without the LM head."""
        raise NotImplementedError

    def image_token_id(self, model) -> int:
        raise NotImplementedError

    def image_grids(self, inputs, model) -> list[tuple[int, int]]:
        """Per image, the ``(rows, cols)`` grid its visual tokens lie on, in token order (row-major)."""
        raise NotImplementedError

    def expand_image_placeholders(self, text: str, grids: list[tuple[int, int]], processor) -> str:
        """The text the processor actually tokenizes (one placeholder per visual token)."""
        raise NotImplementedError


class QwenVLAdapter(VLMAdapter):
    """Qwen2-VL and Qwen2.5-VL: ``<|image_pad|>`` tokens, one per merged block of
    ``spatial_merge_size x spatial_merge_size`` patches (2 x 2 in the released models), row-major over the grid."""

    model_types = ("qwen2_vl", "qwen2_5_vl")

    def text_config(self, model):
        return model.config.text_config

    def eager_attention(self, model):
        import importlib

        module = importlib.import_module(type(model).__module__)
        return module.eager_attention_forward

    def decoder(self, model):
        return model.model

    def image_token_id(self, model) -> int:
        return int(model.config.image_token_id)

    def image_grids(self, inputs, model) -> list[tuple[int, int]]:
        merge = int(getattr(model.config.vision_config, "spatial_merge_size", 2))
        grids = []
        for t, h, w in inputs["image_grid_thw"].tolist():
            if t != 1:
                raise ValueError(f"Expected still images (t = 1) in image_grid_thw, got t = {t}.")
            grids.append((h // merge, w // merge))
        return grids

    def expand_image_placeholders(self, text, grids, processor):
        token = processor.image_token
        pieces = text.split(token)
        if len(pieces) - 1 != len(grids):
            raise ValueError(f"The prompt has {len(pieces) - 1} image placeholders for {len(grids)} images.")
        out = pieces[0]
        for (rows, cols), piece in zip(grids, pieces[1:]):
            out += token * (rows * cols) + piece
        return out


ADAPTERS: list[type[VLMAdapter]] = [QwenVLAdapter]


def adapter_for(model) -> VLMAdapter:
    for cls in ADAPTERS:
        if cls.matches(model):
            return cls()
    known = sorted(t for cls in ADAPTERS for t in cls.model_types)
    raise ValueError(
        f"No attention adapter for model_type {getattr(model.config, 'model_type', None)!r} (known: {known}). "
        "Add a VLMAdapter subclass to trl_curriculum.difficulty.attention.ADAPTERS."
    )


@dataclass
class AttentionProbe:
    """Which rows to capture for one batch, and what was captured, layer by layer.

    Args:
        query_index: ``(B, Q)`` positions of the selected text queries (padded entries are ignored).
        query_valid: ``(B, Q)`` which entries of ``query_index`` are real.
        image_index: ``(B, N)`` positions of the image tokens (padded entries are ignored).
        image_valid: ``(B, N)``.
        attention_mask: ``(B, L)`` the 2-D padding mask of the batch.
    """

    query_index: torch.Tensor
    query_valid: torch.Tensor
    image_index: torch.Tensor
    image_valid: torch.Tensor
    attention_mask: torch.Tensor

    def __post_init__(self):
        self.layers: dict[int, torch.Tensor] = {}
        length = self.attention_mask.shape[1]
        keys = torch.arange(length, device=self.attention_mask.device)
        causal = keys[None, None, :] <= self.query_index[:, :, None]
        # padded query entries may see every key: they are weighted 0, and an all-masked row would be NaN
        self.allowed = (causal & self.attention_mask.bool()[:, None, :]) | ~self.query_valid[:, :, None]  # (B, Q, L)

    def record(self, layer: int, query: torch.Tensor, key: torch.Tensor, scaling: float) -> None:
        batch, heads, _, dim = query.shape
        kv_heads = key.shape[1]
        q = query.gather(2, self.query_index[:, None, :, None].expand(batch, heads, -1, dim))
        q = q.reshape(batch, kv_heads, heads // kv_heads, -1, dim).float()
        scores = torch.einsum("bkgqd,bkld->bkgql", q, key.float()) * scaling
        scores = scores.masked_fill(~self.allowed[:, None, None], float("-inf"))
        probs = scores.softmax(dim=-1)
        image = probs.gather(-1, self.image_index[:, None, None, None, :].expand(*probs.shape[:4], -1))
        per_query = image.mean(dim=(1, 2))  # heads: (B, Q, N)
        weights = self.query_valid.float()
        fused = (per_query * weights[:, :, None]).sum(1) / weights.sum(1, keepdim=True).clamp_min(1.0)
        self.layers[layer] = fused * self.image_valid.float()

    def stacked(self) -> torch.Tensor:
        """``(layers, B, N)`` in layer order."""
        return torch.stack([self.layers[i] for i in sorted(self.layers)])


_ACTIVE: list[AttentionProbe] = []


def _probe_attention(original, eager):
    def attention(module, query, key, value, attention_mask, scaling=None, **kwargs):
        fn = ALL_ATTENTION_FUNCTIONS.get_interface(original, eager) if original != "eager" else eager
        output = fn(module, query, key, value, attention_mask, scaling=scaling, **kwargs)
        if _ACTIVE and query.shape[2] > 1:  # a prefill: decoding steps of a generate() are not probed
            _ACTIVE[-1].record(module.layer_idx, query, key, scaling if scaling is not None else module.scaling)
        return output

    return attention


@contextlib.contextmanager
def capture_attention(model, probe: AttentionProbe, adapter: VLMAdapter | None = None):
    """Within the block, forwards of ``model`` record ``probe``'s rows in every text decoder layer."""
    adapter = adapter or adapter_for(model)
    config = adapter.text_config(model)
    original = config._attn_implementation or "eager"
    eager = adapter.eager_attention(model)
    # One wrapper per (implementation, model family): each family has its own eager function, so a name shared
    # across families would keep the first family's.
    name = f"sade_probe+{original}+{eager.__module__.rsplit('.', 1)[-1]}"
    if name not in ALL_ATTENTION_FUNCTIONS._global_mapping:
        ALL_ATTENTION_FUNCTIONS.register(name, _probe_attention(original, eager))
        mask = ALL_MASK_ATTENTION_FUNCTIONS._global_mapping.get(
            original, ALL_MASK_ATTENTION_FUNCTIONS._global_mapping["sdpa"]
        )
        ALL_MASK_ATTENTION_FUNCTIONS.register(name, mask)
    config._attn_implementation = name
    _ACTIVE.append(probe)
    try:
        yield probe
    finally:
        _ACTIVE.pop()
        config._attn_implementation = original


def layer_weights(num_layers: int, fusion: str = "linear", last_k: int = 4, layer: int = -1) -> np.ndarray:
    """Weights of each decoder layer in the fused map (sum to 1).

    ``linear``: 1..L, normalised (the paper: higher layers weigh more); ``uniform``; ``last_k``: the last k
    layers equally; ``single``: one layer (negative indices count from the end).
    """
    if fusion == "linear":
        w = np.arange(1, num_layers + 1, dtype=np.float64)
    elif fusion == "uniform":
        w = np.ones(num_layers)
    elif fusion == "last_k":
        if not 1 <= last_k <= num_layers:
            raise ValueError(f"last_k must lie in [1, {num_layers}], got {last_k}.")
        w = np.zeros(num_layers)
        w[-last_k:] = 1.0
    elif fusion == "single":
        if not -num_layers <= layer < num_layers:
            raise ValueError(f"layer must lie in [-{num_layers}, {num_layers - 1}], got {layer}.")
        w = np.zeros(num_layers)
        w[layer] = 1.0
    else:
        raise ValueError(f"Unknown layer fusion {fusion!r}; expected one of {LAYER_FUSIONS}.")
    return w / w.sum()
