"""The export file side (addon/export.py) without Blender: the engine's UV rasterizer reproduces a
linear field at every covered pixel, the grid texture holds the grid sampled at each texel's
surface point, the VDB frame reads back through the engine's reader with its grids
and placement, and file names end in the frame number as Blender's sequences want."""
import os

import numpy as np
import pytest

import _addon


@pytest.fixture(scope="module")
def export(ln):
    return _addon.module("export")


def test_rasterized_linear_field_is_exact_where_covered(export):
    # Two triangles over the unit UV square; vertex values linear in (u, v): barycentric
    # interpolation gives the field itself at every covered pixel centre.
    uv_v = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    uv = uv_v[tris]
    values = np.c_[2.0 * uv_v[:, 0], 0.5 + uv_v[:, 1], 0.25 * uv_v[:, 0] + 3.0 * uv_v[:, 1]].astype(np.float32)
    size = 32
    img = export.uv_texture(uv, values[tris], size)
    assert img.shape == (size, size, 4) and img.dtype == np.float32
    ys, xs = np.mgrid[0:size, 0:size]
    u, v = (xs + 0.5) / size, (ys + 0.5) / size   # row 0 at the bottom
    want = np.stack([2.0 * u, 0.5 + v, 0.25 * u + 3.0 * v], -1)
    assert (img[..., 3] == 1).all()
    np.testing.assert_allclose(img[..., :3], want, rtol=0, atol=1e-5)


def test_grid_texture_samples_the_grid_at_the_texel_surface_point(ln, export):
    # A square in the plane z = 0.3 (metres) mapped onto the UV square: texel (x, y)'s surface point
    # is (0.2 + 0.4 u, 0.1 + 0.4 v, 0.3). The grid holds a linear ramp, which trilinear sampling
    # reproduces exactly away from the clamped border.
    uv_v = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    p_v = np.c_[0.2 + 0.4 * uv_v[:, 0], 0.1 + 0.4 * uv_v[:, 1], np.full(4, 0.3)]
    h, origin, n = 0.05, np.array([0.0, 0.0, 0.0]), 16
    i, j, k = np.meshgrid(*(np.arange(n),) * 3, indexing='ij')
    centres = np.stack([i, j, k], -1) * h + origin + 0.5 * h
    ramp = lambda p: np.stack([p[..., 0] + 2 * p[..., 1], 3 * p[..., 2], p[..., 0] * 0 + 1], -1)  # noqa: E731
    volume = ramp(centres).astype(np.float32)
    sample = export.grid_sampler(volume, np.ones((n,) * 3, bool), origin, h)
    size = 16
    img = export.grid_texture(uv_v[tris], p_v[tris], sample, size)
    ys, xs = np.mgrid[0:size, 0:size]
    u, v = (xs + 0.5) / size, (ys + 0.5) / size
    surface = np.stack([0.2 + 0.4 * u, 0.1 + 0.4 * v, np.full_like(u, 0.3)], -1)
    assert (img[..., 3] == 1).all()
    np.testing.assert_allclose(img[..., :3], ramp(surface), rtol=0, atol=1e-5)


def test_vdb_frame_reads_back(ln, export, tmp_path):
    vol = np.random.default_rng(3).random((5, 4, 3, 3)).astype(np.float32)
    solid = np.zeros((5, 4, 3), bool)
    solid[1:4, 1:3, 1] = True
    path = export.write_vdb_frame(str(tmp_path), "Suzanne/1", 7, vol, (0.1, -0.2, 0.3), 0.05, solid=solid)
    assert path == export.vdb_path(str(tmp_path), "Suzanne/1", 7) and path.endswith("_0007.vdb")
    assert [n for n in os.listdir(os.path.dirname(path)) if n.startswith(".tmp-")] == []
    got = ln.read_vdb(path, "radiance")
    np.testing.assert_array_equal(got["data"], vol)
    M = np.asarray(got["index_to_local"])
    np.testing.assert_allclose(M @ [0, 0, 0, 1], [0.1 + 0.025, -0.2 + 0.025, 0.3 + 0.025, 1], atol=1e-9)
    # The reader returns a grid's active box: the solid voxels, placed where they are.
    dens = ln.read_vdb(path, "density")
    assert dens["data"].shape == (3, 2, 1) and (dens["data"] == 1.0).all()
    np.testing.assert_allclose(np.asarray(dens["index_to_local"]) @ [0, 0, 0, 1],
                               [0.1 + 1.5 * 0.05, -0.2 + 1.5 * 0.05, 0.3 + 1.5 * 0.05, 1], atol=1e-9)


def test_exr_frame_is_written_with_the_engines_writer(export, tmp_path):
    uv = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]])
    path = export.write_exr_frame(str(tmp_path), "Obj", 12, export.uv_texture(uv, np.ones((1, 3, 3)), 8))
    assert path == export.exr_path(str(tmp_path), "Obj", 12) and path.endswith("_0012.exr")
    with open(path, "rb") as f:
        assert f.read(4) == b"\x76\x2f\x31\x01"   # the OpenEXR magic number
