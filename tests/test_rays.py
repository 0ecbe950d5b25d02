import math

import torch

from ncsdf.render.rays import camera_rays, near_far_from_box, pixel_directions_camera


def test_pixel_directions_match_hand_computed_pixels():
    K = torch.tensor([[100.0, 0.0, 50.0], [0.0, 200.0, 25.0], [0.0, 0.0, 1.0]])
    u = torch.tensor([50.0, 150.0, 50.0, 0.0])
    v = torch.tensor([25.0, 25.0, 225.0, 0.0])
    d = pixel_directions_camera(u, v, K)
    # principal point -> optical axis; (u=150) is one focal length right -> 45 deg; v down is +y.
    expected = torch.tensor([
        [0.0, 0.0, 1.0],
        [1.0 / math.sqrt(2), 0.0, 1.0 / math.sqrt(2)],
        [0.0, 1.0 / math.sqrt(2), 1.0 / math.sqrt(2)],
    ])
    assert torch.allclose(d[:3], expected, atol=1e-6)
    raw = torch.tensor([-0.5, -0.125, 1.0])
    assert torch.allclose(d[3], raw / raw.norm(), atol=1e-6)


def test_camera_rays_rotate_into_world_and_start_at_centre():
    K = torch.tensor([[10.0, 0.0, 5.0], [0.0, 10.0, 5.0], [0.0, 0.0, 1.0]])
    c2w = torch.eye(4)
    # camera looking along world +x: camera z -> world x, camera x -> world -y, camera y -> world -z
    c2w[:3, :3] = torch.tensor([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c2w[:3, 3] = torch.tensor([0.1, 0.2, 0.3])
    o, d = camera_rays(torch.tensor([5.0, 15.0]), torch.tensor([5.0, 5.0]), K, c2w)
    assert torch.allclose(o, c2w[:3, 3].expand(2, 3))
    assert torch.allclose(d[0], torch.tensor([1.0, 0.0, 0.0]), atol=1e-6)
    assert torch.allclose(d[1], torch.tensor([1.0, -1.0, 0.0]) / math.sqrt(2), atol=1e-6)


def test_near_far_from_box():
    o = torch.tensor([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 3.0, 0.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    near, far = near_far_from_box(o, d)
    assert torch.allclose(near[:2, 0], torch.tensor([0.0, 0.0]))
    assert torch.allclose(far[:2, 0], torch.tensor([1.0, 1.5]))
    assert far[2, 0] == near[2, 0]  # misses the box: empty interval
    diag = torch.tensor([[1.0, 1.0, 1.0]]) / math.sqrt(3)
    near, far = near_far_from_box(torch.zeros(1, 3), diag)
    assert math.isclose(far.item(), math.sqrt(3), rel_tol=1e-5)
