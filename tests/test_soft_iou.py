import numpy as np
import pytest
import torch

from trl_curriculum.difficulty import difficulty, soft_iou


def test_soft_iou_by_hand():
    heat = np.array([[1.0, 0.5], [0.0, 0.0]])
    mask = np.array([[1, 0], [1, 0]])
    # overlap 1, sum H 1.5, sum M 2 -> 1 / (1.5 + 2 - 1)
    assert soft_iou(heat, mask) == pytest.approx(1 / 2.5)
    assert difficulty(heat, mask) == pytest.approx(1 - 1 / 2.5)
    assert soft_iou(mask.astype(float), mask) == 1.0


def test_empty_mask_and_zero_heatmap_are_safe():
    zeros = np.zeros((3, 3))
    assert soft_iou(zeros, zeros) == 0.0 and difficulty(zeros, zeros) == 1.0
    assert soft_iou(np.ones((3, 3)), zeros) == 0.0
    assert soft_iou(zeros, np.ones((3, 3))) == 0.0


def test_torch_and_batches_agree_with_numpy():
    rng = np.random.default_rng(0)
    heat, mask = rng.random((4, 5, 6)), rng.random((4, 5, 6)) > 0.5
    expected = soft_iou(heat, mask)
    got = soft_iou(torch.tensor(heat), torch.tensor(mask))
    assert expected.shape == (4,) and isinstance(got, torch.Tensor)
    np.testing.assert_allclose(got.numpy(), expected)
    with pytest.raises(ValueError, match="same shape"):
        soft_iou(heat, mask[:, :4])
