"""CurriculumGRPOConfig's validation (``trl_curriculum/config.py``): every bad setting is refused when the config is
made, naming the setting and its value."""

import numpy as np
import pytest
from factory import grpo_config

FLOAT_SETTINGS = [
    "curriculum_mu0",
    "curriculum_sigma",
    "curriculum_power",
    "curriculum_target_reward",
    "curriculum_eta",
    "curriculum_alpha",
    "curriculum_reward_ema",
    "curriculum_online_weight",
]


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", FLOAT_SETTINGS)
def test_every_float_setting_refuses_nan_and_inf(tmp_path, name, value):
    with pytest.raises(ValueError, match=f"{name}"):
        grpo_config(tmp_path, curriculum="adaptive", **{name: value})


@pytest.mark.parametrize(
    "reward_range", [[0.0, float("inf")], [float("nan"), 1.0], [1.0, 0.0], [-1e308, 1e308], [True, 2.0]]
)
def test_reward_range_must_be_finite_and_ordered(tmp_path, reward_range):
    with pytest.raises(ValueError, match="curriculum_reward_range must be"):
        grpo_config(tmp_path, curriculum="adaptive", curriculum_reward_range=reward_range)


def test_numpy_numbers_are_settings_like_python_s(tmp_path):
    """A value from numpy (a sweep's np.linspace) is checked as the number it is, and stored as Python's, so the
    config still saves as JSON."""
    config = grpo_config(
        tmp_path,
        curriculum="adaptive",
        curriculum_sigma=np.float32(0.25),
        curriculum_reward_range=[np.float64(0.0), np.int64(2)],
    )
    assert type(config.curriculum_sigma) is float and config.curriculum_sigma == 0.25
    assert config.curriculum_reward_range == [0.0, 2] and '"curriculum_sigma": 0.25' in config.to_json_string()
    with pytest.raises(ValueError, match="curriculum_sigma must be a finite number > 0, got -0.5"):
        grpo_config(tmp_path, curriculum="gaussian", curriculum_sigma=np.float32(-0.5))


@pytest.mark.parametrize("sigma", [0.0, -0.3])
def test_sigma_must_be_positive(tmp_path, sigma):
    with pytest.raises(ValueError, match="curriculum_sigma must be a finite number > 0"):
        grpo_config(tmp_path, curriculum="gaussian", curriculum_sigma=sigma)


def test_unknown_curriculum_is_named(tmp_path):
    with pytest.raises(ValueError, match="'sorted'"):
        grpo_config(tmp_path, curriculum="sorted")
