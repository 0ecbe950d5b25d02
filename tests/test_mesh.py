import numpy as np
import pytest
import torch

from ncsdf.mesh.extract import extract_mesh, to_world


def test_marching_cubes_sphere_faces_free_space_and_scales_to_world():
    mesh = extract_mesh(lambda p: 0.5 - p.norm(dim=-1, keepdim=True), 48, progress=False, chunk=4096)
    r = np.linalg.norm(mesh.vertices, axis=1)
    assert abs(r.mean() - 0.5) < 5e-3
    # free space (SDF > 0) is inside: faces must point toward the centre
    assert ((mesh.face_normals * -mesh.triangles_center).sum(1) > 0).all()
    scale_mat = np.diag([2.0, 2.0, 2.0, 1.0])
    scale_mat[:3, 3] = [1.0, -2.0, 3.0]
    world = to_world(mesh, scale_mat)
    assert abs(np.linalg.norm(world.vertices - [1.0, -2.0, 3.0], axis=1).mean() - 1.0) < 1e-2
    assert ((world.face_normals * ([1.0, -2.0, 3.0] - world.triangles_center)).sum(1) > 0).all()


def test_mesh_of_sdf_without_zero_crossing_is_a_clear_error():
    with pytest.raises(ValueError, match="no zero crossing"):
        extract_mesh(lambda p: torch.ones_like(p[..., :1]), 16, progress=False)


def test_sparse_grid_gives_the_dense_mesh_and_evaluates_fewer_points():
    from ncsdf.mesh.extract import evaluate_sdf_grid, marching_cubes_mesh, sparse_sdf_grid

    def rippled_sphere(p):
        return 0.5 - p.norm(dim=-1, keepdim=True) + 0.05 * torch.sin(8 * p[..., :1])

    for resolution in (97, 100):  # whole blocks, and a grid padded to whole blocks
        dense = marching_cubes_mesh(evaluate_sdf_grid(rippled_sphere, resolution, progress=False))
        sparse = extract_mesh(rippled_sphere, resolution, progress=False, chunk=4096)
        assert len(dense.faces) > 1000
        assert np.array_equal(dense.faces, sparse.faces) and np.array_equal(dense.vertices, sparse.vertices)
    _, share = sparse_sdf_grid(rippled_sphere, 129, progress=False)
    assert share < 0.5


def test_sparse_grid_is_exact_at_every_zero_crossing_of_a_thin_shell():
    """A 1.5-cell-thick shell: blocks without a crossing must not hide it (their corners are far)."""
    from ncsdf.mesh.extract import evaluate_sdf_grid, sparse_sdf_grid

    def shell(p):
        return (p.norm(dim=-1, keepdim=True) - 0.6).abs() - 0.02

    dense = evaluate_sdf_grid(shell, 81, progress=False)
    sparse, _ = sparse_sdf_grid(shell, 81, progress=False)
    assert np.array_equal(np.sign(dense), np.sign(sparse))
    sign = dense > 0
    corners = [sign[i:80 + i, j:80 + j, k:80 + k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    crossing = np.argwhere(np.any(corners, axis=0) & ~np.all(corners, axis=0))
    assert len(crossing) > 1000
    for offset in np.ndindex(2, 2, 2):  # every corner of every crossing cell holds the exact value
        c = crossing + offset
        assert np.array_equal(sparse[c[:, 0], c[:, 1], c[:, 2]], dense[c[:, 0], c[:, 1], c[:, 2]])
