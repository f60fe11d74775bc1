"""What the CityNav recipes chain (``citynav.pipeline``): the processor sees the map in the frame the prompt's
coordinates are in, an evaluation reads back the resolution its model trained at, and the LoRA scopes train what
the released code trains."""

import json

import pytest
from factory import tiny_vlm
from trl import ModelConfig

from citynav.data import CityNav
from citynav.pipeline import (
    LORA_SCOPES,
    CityNavDataArguments,
    evaluation_settings,
    load_vision_model,
    peft_config_for,
    save_run_settings,
)
from citynav.render import render_episode


def test_the_processor_takes_the_rendered_map_in_its_own_frame(city_root, vlm_cache):
    _, _, path = tiny_vlm(vlm_cache)  # its processor caps images at 64 visual tokens (50,176 px)
    data = CityNav(city_root)
    episode = data.episodes("val_seen").episodes[0]
    budget = 160_000
    image = render_episode(data, episode, max_pixels=budget).image
    height, width = image.shape[:2]
    for max_pixels, agrees in ((budget, True), (None, False)):
        _, processor, _ = load_vision_model(ModelConfig(model_name_or_path=str(path)), max_pixels=max_pixels)
        _, grid_h, grid_w = processor.image_processor(images=[image], return_tensors="pt")["image_grid_thw"][
            0
        ].tolist()
        seen_h, seen_w = grid_h * 14, grid_w * 14  # the pixels the model sees
        within_grid = abs(seen_h - height) < 28 and abs(seen_w - width) < 28  # Qwen's 28-px patch grid
        assert within_grid == agrees, (max_pixels, (seen_w, seen_h), (width, height))
    # without the run's budget the processor shrinks the map to its own cap (about sqrt(50176 / 160000) = 0.56 of
    # each side): the prompt's pixel coordinates (the rendered frame) would no longer be the model's
    assert seen_w < 0.6 * width


def test_an_evaluation_reads_back_the_resolution_its_model_trained_at(tmp_path):
    args = CityNavDataArguments(max_pixels=16032016, prompt="released")
    save_run_settings(args, tmp_path / "run", eval_protocol="flightgpt")
    checkpoint = tmp_path / "run" / "checkpoint-250"
    checkpoint.mkdir()
    for model in (tmp_path / "run", checkpoint):
        values, origin = evaluation_settings({"max_pixels": None, "metres_per_pixel": None, "prompt": None}, model)
        assert values == {"max_pixels": 16032016, "metres_per_pixel": None, "prompt": "released"}
        assert "max_pixels=16032016 (as trained" in origin
    values, origin = evaluation_settings({"max_pixels": 1003520, "metres_per_pixel": None, "prompt": None}, checkpoint)
    assert values["max_pixels"] == 1003520 and "max_pixels=1003520 (given)" in origin
    values, origin = evaluation_settings({"max_pixels": None, "prompt": None}, "Qwen/Qwen2.5-VL-7B-Instruct")
    assert values["max_pixels"] == 1024 * 1024 and "(default)" in origin  # a model no recipe trained
    (tmp_path / "run" / "citynav_run.json").write_text("{torn")
    with pytest.raises(ValueError, match="citynav_run.json cannot be read"):
        evaluation_settings({}, checkpoint)


@pytest.mark.parametrize(
    "scope, lm_head, mlp",
    [("all_linear_but_vision", True, True), ("language_model_linear", False, True), ("attention", False, False)],
)
def test_lora_scopes_train_what_their_code_trains(vlm_cache, scope, lm_head, mlp):
    from peft import get_peft_model

    model, _, _ = tiny_vlm(vlm_cache)
    config = peft_config_for(ModelConfig(use_peft=True, lora_r=2, lora_alpha=4), scope)
    assert config.target_modules == LORA_SCOPES[scope]
    names = [n for n, _ in get_peft_model(model, config).named_parameters() if "lora_A" in n]
    assert names and not any("visual" in n for n in names)  # the vision tower stays frozen in every scope
    assert any("lm_head" in n for n in names) == lm_head  # the released GRPO trainer's find_all_linear_names
    assert any("mlp.gate_proj" in n for n in names) == mlp
    json.dumps(config.to_dict(), default=str)  # the adapter's config saves


def test_a_lora_on_a_tied_lm_head_merges_without_changing_the_input_embeddings(vlm_cache, tmp_path):
    """The tiny model ties lm_head to the input embeddings, as Qwen2.5-VL-3B does; all_linear_but_vision puts a
    LoRA on lm_head. Merged as PEFT does by default, the lm_head update lands in the shared matrix as well."""
    import torch
    from peft import get_peft_model
    from transformers import AutoModelForImageTextToText

    from citynav.pipeline import merge_lora

    model, _, _ = tiny_vlm(vlm_cache)
    assert model.get_output_embeddings().weight is model.get_input_embeddings().weight
    embeddings = model.get_input_embeddings().weight.detach().clone()
    peft_model = get_peft_model(
        model, peft_config_for(ModelConfig(use_peft=True, lora_r=2, lora_alpha=4), "all_linear_but_vision")
    )
    with torch.no_grad():  # a trained adapter (B is zero at init)
        for name, parameter in peft_model.named_parameters():
            if "lora_B" in name:
                parameter.normal_(0, 0.5)
    ids = torch.tensor([[5, 9, 2, 7, 11]])
    with torch.no_grad():
        adapted = peft_model.eval()(input_ids=ids).logits  # eval: no LoRA dropout
    merged = merge_lora(peft_model)
    assert torch.equal(merged.get_input_embeddings().weight, embeddings)
    assert all(p.requires_grad for p in merged.parameters())  # trainable whole, as a loaded model is
    with torch.no_grad():
        torch.testing.assert_close(merged(input_ids=ids).logits, adapted, rtol=1e-4, atol=1e-4)
    merged.save_pretrained(tmp_path / "merged")
    reloaded = AutoModelForImageTextToText.from_pretrained(tmp_path / "merged")
    with torch.no_grad():
        torch.testing.assert_close(reloaded(input_ids=ids).logits, adapted, rtol=1e-4, atol=1e-4)


def test_a_saved_adapter_merges_from_disk_as_a_sharded_sft_run_needs(vlm_cache, tmp_path):
    import torch
    from peft import get_peft_model

    from citynav.pipeline import merge_saved_adapter

    model, _, base_path = tiny_vlm(vlm_cache)
    peft_model = get_peft_model(
        model, peft_config_for(ModelConfig(use_peft=True, lora_r=2, lora_alpha=4), "attention")
    )
    with torch.no_grad():  # a trained adapter: B is zero at init, which would merge to the base unchanged
        for name, parameter in peft_model.named_parameters():
            if "lora_B" in name:
                parameter.normal_(0, 0.5)
    peft_model.save_pretrained(tmp_path / "adapter")
    config = json.loads((tmp_path / "adapter" / "adapter_config.json").read_text())
    config["base_model_name_or_path"] = str(base_path)
    (tmp_path / "adapter" / "adapter_config.json").write_text(json.dumps(config))
    in_memory = peft_model.merge_and_unload().state_dict()
    merged = merge_saved_adapter(tmp_path / "adapter", ModelConfig())  # GRPO from an adapter folder loads this
    assert all(p.requires_grad for p in merged.parameters())  # PEFT had frozen every base weight
    from_disk = merged.state_dict()
    assert set(from_disk) == set(in_memory)
    changed = [k for k in in_memory if "q_proj.weight" in k and "visual" not in k]
    assert changed and all(torch.allclose(from_disk[k], in_memory[k], atol=1e-6) for k in in_memory)
    from transformers import AutoModelForImageTextToText

    base = AutoModelForImageTextToText.from_pretrained(base_path).state_dict()
    assert not torch.allclose(base[changed[0]], from_disk[changed[0]])  # the adapter is in it


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"train_limit": 0}, "train_limit must be an integer >= 1"),
        ({"train_limit": -1}, "train_limit must be an integer >= 1"),
        ({"view_altitude_m": 1e9}, r"view_altitude_m must be a height in metres in \(0, 10000\)"),
        ({"view_altitude_m": 0.0}, r"view_altitude_m must be a height in metres in \(0, 10000\)"),
    ],
)
def test_training_data_settings_that_mean_nothing_are_refused(settings, message):
    from citynav.pipeline import CityNavTrainingArguments

    with pytest.raises(ValueError, match=message):
        CityNavTrainingArguments(**settings)


def test_the_build_refuses_a_view_altitude_from_any_caller(city_root):
    from citynav.build import build_dataset

    with pytest.raises(ValueError, match="view_altitude_m must be a height in metres"):
        build_dataset(CityNav(city_root), "val_seen", max_pixels=64 * 64, view_altitude_m=float("inf"))
