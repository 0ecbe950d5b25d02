import math
import pytest

import torch

from ncsdf.render.rays import world_to_camera
from ncsdf.systems.losses import color_loss, eikonal_loss, normal_loss
from ncsdf.systems.neus import warmup_cosine


def test_color_loss_is_mean_l1():
    assert math.isclose(color_loss(torch.zeros(2, 3), torch.full((2, 3), 0.25)).item(), 0.25)


def test_normal_loss_known_values():
    z = torch.tensor([[0.0, 0.0, 1.0]])
    x = torch.tensor([[1.0, 0.0, 0.0]])
    assert normal_loss(z, z).item() < 1e-6
    # orthogonal unit vectors: L1 = 2, 1 - cos = 1
    assert math.isclose(normal_loss(x, z).item(), 3.0, rel_tol=1e-6)
    # opposite: L1 = 2, 1 - cos = 2; the prediction is normalised first
    assert math.isclose(normal_loss(-3 * z, z).item(), 4.0, rel_tol=1e-6)


def test_eikonal_loss_known_values():
    g = torch.tensor([[3.0, 4.0, 0.0], [0.0, 1.0, 0.0]])
    assert math.isclose(eikonal_loss(g).item(), (16.0 + 0.0) / 2)


def test_world_to_camera_applies_transpose():
    R = torch.tensor([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])  # camera x -> world y
    assert torch.allclose(world_to_camera(torch.tensor([[0.0, 1.0, 0.0]]), R), torch.tensor([[1.0, 0.0, 0.0]]))


def test_warmup_cosine_schedule():
    assert math.isclose(warmup_cosine(0, 10, 110, 0.05), 0.1)
    assert math.isclose(warmup_cosine(10, 10, 110, 0.05), 1.0)
    assert math.isclose(warmup_cosine(60, 10, 110, 0.05), 0.05 + 0.95 * 0.5)
    assert math.isclose(warmup_cosine(500, 10, 110, 0.05), 0.05)


def test_color_loss_ray_sum_is_the_per_ray_l1_norm():
    pred, target = torch.zeros(2, 3), torch.tensor([[0.1, 0.2, 0.3], [0.0, 0.0, 0.6]])
    assert math.isclose(color_loss(pred, target, "ray_sum").item(), 0.6, rel_tol=1e-6)
    assert math.isclose(color_loss(pred, target, "mean").item(), 0.2, rel_tol=1e-6)
    with pytest.raises(ValueError, match="ray_sum"):
        color_loss(pred, target, "sum")
