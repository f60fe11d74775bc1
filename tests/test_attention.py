"""The probe's rows equal eager output_attentions rows; tokens map onto the right grid cells."""

import numpy as np
import pytest
import torch
from factory import tiny_vlm
from PIL import Image

from trl_curriculum.difficulty import DifficultyEstimator, capture_attention, layer_weights
from trl_curriculum.difficulty.attention import AttentionProbe
from trl_curriculum.difficulty.scorer import as_messages

PROMPTS = [
    [
        {"role": "system", "content": "You are a UAV."},
        {"role": "user", "content": "Find the white car parked north of St Mary's Church."},
    ],
    [{"role": "user", "content": "The red building."}],  # shorter: left-padded in the batch
]


def images(sizes=((112, 140), (168, 112))):
    return [
        Image.fromarray((np.random.default_rng(i).random((h, w, 3)) * 255).astype("uint8"))
        for i, (h, w) in enumerate(sizes)
    ]


@pytest.fixture(scope="module")
def vlm(vlm_cache):
    model, processor, _ = tiny_vlm(vlm_cache)
    return model.eval(), processor


def test_selected_rows_equal_eager_output_attentions(vlm):
    model, processor = vlm
    estimator = DifficultyEstimator(model, processor)
    messages = [as_messages(p) for p in PROMPTS]
    inputs, probe, grids, queries, _ = estimator._inputs(messages, images(), ["white car", "red building"])
    assert inputs["attention_mask"][1].min() == 0  # the second row really is padded (on the left)
    assert model.config.text_config._attn_implementation == "sdpa"
    with torch.no_grad():
        with capture_attention(model, probe):
            model.model(**inputs)
        model.config.text_config._attn_implementation = "eager"
        try:
            reference = model.model(**inputs, output_attentions=True).attentions
        finally:
            model.config.text_config._attn_implementation = "sdpa"
    captured = probe.stacked()
    assert captured.shape[0] == len(reference) == model.config.text_config.num_hidden_layers
    for layer, attention in enumerate(reference):
        for row in range(2):
            image = probe.image_index[row][probe.image_valid[row]]
            expected = attention[row][:, queries[row]][:, :, image].mean(dim=(0, 1))
            torch.testing.assert_close(captured[layer, row, : len(image)], expected, atol=1e-5, rtol=0)
    assert model.config.text_config._attn_implementation == "sdpa"  # restored


class ForcedProbe(AttentionProbe):
    """Pushes one image token's key along the selected queries: attention is forced onto that patch."""

    forced_token = 0

    def record(self, layer, query, key, scaling):
        key = key.clone()
        for row in range(key.shape[0]):
            position = self.image_index[row, self.forced_token]
            q = query[row][:, self.query_index[row][self.query_valid[row]]].mean(dim=1)  # (heads, dim)
            kv = key.shape[1]
            key[row, :, position] = 60.0 * q.view(kv, -1, q.shape[-1]).mean(1) / q.norm(dim=-1).mean()
        super().record(layer, query, key, scaling)


def test_attention_forced_onto_a_known_patch_lights_the_right_cell(vlm, monkeypatch):
    model, processor = vlm
    estimator = DifficultyEstimator(model, processor)
    image = images(((112, 168),))[0]  # 4 x 6 merged cells of 28 px
    rows, cols = 4, 6
    forced = 2 * cols + 4  # row 2, column 4
    monkeypatch.setattr(ForcedProbe, "forced_token", forced)
    monkeypatch.setattr("trl_curriculum.difficulty.scorer.AttentionProbe", ForcedProbe)
    heat = estimator.heatmaps([PROMPTS[1]], [image], ["red building"])[0]
    assert heat.grid == (rows, cols) and heat.values.shape == (112, 168)
    cell = np.unravel_index(np.argmax(heat.values), heat.values.shape)
    assert cell[0] // 28 == 2 and cell[1] // 28 == 4
    assert heat.values[2 * 28 + 14, 4 * 28 + 14] == pytest.approx(1.0, abs=0.05)
    assert heat.values[14, 14] < 0.2  # min-max normalised: elsewhere dark


def test_target_span_falls_back_to_the_description_then_the_instruction(vlm):
    model, processor = vlm
    estimator = DifficultyEstimator(model, processor)
    heat = estimator.heatmaps(PROMPTS, images(), ["white car", "nowhere to be found"])
    assert heat[0].target_source == "phrase" and heat[1].target_source == "instruction"
    assert heat[1].target_tokens > heat[0].target_tokens
    described = estimator.heatmaps(
        PROMPTS, images(), ["nowhere", "nowhere"], ["Find the white car parked north of St Mary's Church.", None]
    )
    assert described[0].target_source == "description" and heat[0].target_tokens < described[0].target_tokens
    for h in heat:
        assert h.values.min() >= 0 and h.values.max() <= 1


def test_layer_fusion_weights():
    np.testing.assert_allclose(layer_weights(4), [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(layer_weights(4, "uniform"), [0.25] * 4)
    np.testing.assert_allclose(layer_weights(4, "last_k", last_k=2), [0, 0, 0.5, 0.5])
    np.testing.assert_allclose(layer_weights(4, "single", layer=-1), [0, 0, 0, 1])
    with pytest.raises(ValueError, match="Unknown layer fusion 'max'"):
        layer_weights(4, "max")


def test_whitespace_target_falls_back_and_words_match_whole():
    from trl_curriculum.difficulty.scorer import _span

    text = "<img> The scarlet building next to the car."
    assert _span(text, 5, "car", None, []) == ((text.rindex("car"), text.rindex("car") + 3), "phrase")
    assert _span(text, 5, "   ", "the scarlet building", []) == ((6, 26), "description")
    assert _span(text, 5, "", None, ["The scarlet ", "building next to the car."]) == ((6, len(text)), "instruction")


def test_several_user_text_blocks_select_the_same_tokens_as_one(vlm):
    model, processor = vlm
    estimator = DifficultyEstimator(model, processor)
    one = [{"role": "user", "content": "Find the red building."}]
    split = [
        {"role": "user", "content": [{"type": "text", "text": "Find the "}, {"type": "text", "text": "red building."}]}
    ]
    whole, parts = estimator.heatmaps([one, split], images(), ["   ", None])
    assert whole.target_source == parts.target_source == "instruction"
    assert whole.target_tokens == parts.target_tokens


def test_grid_follows_the_configs_spatial_merge_size():
    from types import SimpleNamespace

    from trl_curriculum.difficulty.attention import QwenVLAdapter

    model = SimpleNamespace(config=SimpleNamespace(vision_config=SimpleNamespace(spatial_merge_size=4)))
    assert QwenVLAdapter().image_grids({"image_grid_thw": torch.tensor([[1, 8, 12]])}, model) == [(2, 3)]


def recording_eager(module, query, key, value, attention_mask, scaling=None, **kwargs):
    recording_eager.calls += 1
    from transformers.models.qwen2_5_vl.modeling_qwen2_5_vl import eager_attention_forward

    return eager_attention_forward(module, query, key, value, attention_mask, scaling=scaling, **kwargs)


def test_each_model_family_keeps_its_own_eager_function(vlm):
    from trl_curriculum.difficulty.attention import QwenVLAdapter

    class OtherFamily(QwenVLAdapter):
        def eager_attention(self, model):
            return recording_eager

    model, processor = vlm
    estimator = DifficultyEstimator(model, processor)
    inputs, probe, *_ = estimator._inputs([as_messages(PROMPTS[1])], images(((56, 56),)), ["red building"])
    recording_eager.calls = 0
    model.config.text_config._attn_implementation = "eager"
    try:
        with torch.no_grad():
            with capture_attention(model, probe):  # the real family registers its wrapper first
                model.model(**inputs)
            assert recording_eager.calls == 0
            with capture_attention(model, probe, OtherFamily()):
                model.model(**inputs)
    finally:
        model.config.text_config._attn_implementation = "sdpa"
    assert recording_eager.calls == model.config.text_config.num_hidden_layers
