"""Heterogeneous media sources through the module (issue 5): numpy density through bake (a slab
transmits exp(-integral of sigma)), carried vertex attributes, rest-pose material coordinates under
bending, VDB reading and affine sampling, inclusions, and the errors each gives for bad input."""
import os
import sys

import numpy as np
import pytest

from conftest import ROOT, old_bake

sys.path.insert(0, os.path.join(ROOT, 'bench'))
import media_drift  # noqa: E402  (bar_mesh, bend, measure_drift: shared with the drift bench)


def box(lo, hi):
    lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    V = np.array([[hi[0] if c & 1 else lo[0], hi[1] if c & 2 else lo[1], hi[2] if c & 4 else lo[2]]
                  for c in range(8)], np.float32)
    T = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    return V, T


def test_numpy_density_slab_transmits_integrated_sigma(ln):
    """A slab lit from above with sigma(z) = s0 * exp(a (top - z)) given as a numpy density on a
    grid of its own: down a central column, n(bottom) - n(top) must equal the integral of sigma
    between those voxel centres (trapezoid rule of the edge cost; error O(h^2)), and the emitted
    radiance ratio must be exp(-that integral)."""
    depth, s0, a = 0.2, 10.0, 8.0
    V, T = box([-0.5, -0.5, 0.0], [0.5, 0.5, depth])
    # density on a z-only profile grid (1 x 1 x 200 voxels, finer than the bake grid)
    nz = 200
    h_d = depth / nz
    zc = (np.arange(nz) + 0.5) * h_d
    dens = np.exp(a * (depth - zc)).astype(np.float32).reshape(1, 1, nz)
    sun = {'type': 'SUN', 'direction': [0, 0, -1], 'strength': 1.0}
    # one sample across x and y, 2 m wide, so it covers the slab (and its margin) there
    M = np.diag([2.0, 2.0, h_d, 1.0])
    M[:3, 3] = [0.0, 0.0, 0.5 * h_d]
    src = ln.MediumSource(kind='WORLD_GRID', data=dens, index_to_world=M)
    r = old_bake(ln, V, T, [sun], {'sigma_t': s0}, medium=src, voxel_size=0.01, channels=1, return_volume=True)
    g = r['grid']
    n, L = r['paths'], r['volume']
    i, j = g.shape[0] // 2, g.shape[1] // 2
    col = np.nonzero(g.solid[i, j])[0]
    top, bot = col.max(), col.min()
    z = g.origin[2] + (np.array([bot, top]) + 0.5) * g.voxel_size
    # integral of s0 exp(a (depth - z)) dz from z_bot to z_top
    integral = s0 / a * (np.exp(a * (depth - z[0])) - np.exp(a * (depth - z[1])))
    got = float(n[i, j, bot] - n[i, j, top])
    assert got == pytest.approx(integral, rel=0.01), (got, integral)
    assert integral > 2 * s0 * (z[1] - z[0])  # a strong gradient: homogeneous sigma gives s0 * dz
    ratio = float(L[i, j, bot] / L[i, j, top])
    assert ratio == pytest.approx(np.exp(-integral), rel=0.02)
    # the density was used: a homogeneous slab transmits far more
    r0 = old_bake(ln, V, T, [sun], {'sigma_t': s0}, voxel_size=0.01, channels=1, return_volume=True)
    assert r0['volume'][i, j, bot] / r0['volume'][i, j, top] > 10 * ratio


def test_density_on_the_bake_grid_is_taken_exactly(ln):
    """A density sampled on the bake's own grid (what addon/media.py passes) reaches sigma
    unchanged: the trilinear sample at a voxel centre is that voxel's value."""
    V, T = box([0, 0, 0], [0.3, 0.2, 0.1])
    g = ln.voxelize(V, T, voxel_size=0.02)
    rng = np.random.default_rng(1)
    dens = rng.uniform(0.5, 2.0, g.shape).astype(np.float32)
    sun = {'type': 'SUN', 'direction': [0, 0, -1], 'strength': 1.0}
    kw = dict(voxel_size=0.02, channels=1, return_volume=True)
    r = old_bake(ln, V, T, [sun], {'sigma_t': 5.0}, density=dens, density_origin=g.origin,
                density_voxel_size=g.voxel_size, **kw)
    assert r['grid'].shape == g.shape and np.allclose(r['grid'].origin, g.origin)
    # sigma_t halved and density doubled: the same extinction, so the same paths
    dens2 = dens.copy()
    dens2[:, :, :] *= 2
    r2 = old_bake(ln, V, T, [sun], {'sigma_t': 2.5}, density=dens2, density_origin=g.origin,
                 density_voxel_size=g.voxel_size, **kw)
    m = g.solid | g.surface
    np.testing.assert_allclose(r2['paths'][m], r['paths'][m], rtol=1e-5)


def test_bad_numpy_density_is_rejected(ln):
    V, T = box([0, 0, 0], [0.3, 0.2, 0.1])
    sun = {'type': 'SUN', 'direction': [0, 0, -1], 'strength': 1.0}
    bad = np.ones((4, 4, 4), np.float32)
    bad[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match='NaN'):
        old_bake(ln, V, T, [sun], density=bad, density_origin=[0, 0, 0], density_voxel_size=0.1, resolution=8)
    with pytest.raises(ValueError, match='index_to_world'):  # (was density_voxel_size before issue 9)
        old_bake(ln, V, T, [sun], medium=ln.MediumSource(kind='WORLD_GRID', data=np.ones((4, 4, 4))), resolution=8)


def test_carried_vertex_attribute_matches_a_linear_field(ln):
    """Painted attribute = 2x + 1 on a long bar: every voxel away from the end caps reads the value
    at its own x within half a voxel diagonal (x slope 2)."""
    V, T = media_drift.bar_mesh(L=1.0, w=0.1, n=20)
    g = ln.voxelize(V, T, resolution=40)
    mask = g.solid | g.surface
    f = ln.carry_vertex_field(V, T, 2 * V[:, 0] + 1, g.origin, g.voxel_size, mask, outside=-1)
    assert f.shape == g.shape
    assert (f[~mask] == -1).all()
    x = g.origin[0] + (np.arange(g.shape[0]) + 0.5) * g.voxel_size
    X = np.broadcast_to(x[:, None, None], g.shape)
    sel = mask & (X > 0.15) & (X < 0.85)
    assert sel.sum() > 500
    assert np.abs(f[sel] - (2 * X[sel] + 1)).max() <= 2 * 0.87 * g.voxel_size
    two = ln.carry_vertex_field(V, T, np.stack([V[:, 0], -V[:, 0]], 1), g.origin, g.voxel_size, mask)
    assert two.shape == g.shape + (2,)
    with pytest.raises(ValueError, match='one row per vertex'):
        ln.carry_vertex_field(V, T, np.ones(len(V) - 1), g.origin, g.voxel_size, mask)


def test_rest_pose_follows_a_bend(ln):
    """A spherical inclusion marked in rest space stays where the bent surface carries it: the
    centroid of the voxels whose rest point is inside it is within 1 voxel of the bent centre, for
    a quarter turn, while the centre itself moves more than 5 voxels."""
    drift, h, n = media_drift.measure_drift(ln, np.radians(90), resolution=40)
    assert n > 20
    assert drift < 1.0, drift
    # without rest coordinates a sphere marked in deformed space would stay at p0, this far away:
    truth = media_drift.bend(np.array([[0.5, 0, 0]]), np.radians(90))[0]
    assert np.linalg.norm(truth - [0.5, 0, 0]) / h > 5


def test_material_coords_identity_and_shape_errors(ln):
    V, T = box([0, 0, 0], [0.3, 0.2, 0.1])
    g = ln.voxelize(V, T, voxel_size=0.02)
    mask = g.solid | g.surface
    out = ln.material_coords(V, T, V, g.origin, g.voxel_size, mask)
    c = g.origin + (np.argwhere(mask) + 0.5) * g.voxel_size
    np.testing.assert_allclose(out['coords'][mask], c, atol=1e-5)
    assert (out['triangle'][~mask] == -1).all() and (out['triangle'][mask] >= 0).all()
    with pytest.raises(ValueError, match='rest_vertices'):
        ln.material_coords(V, T, V[:-1], g.origin, g.voxel_size, mask)


def test_vdb_grid_read_and_sampled_through_object_transform(ln, tmp_path):
    """write_vdb -> read_vdb -> sample_grid through a Volume-like matrix_world: a linear field is
    reproduced at world points; errors are clear."""
    origin, h = np.array([-0.2, 0.1, 0.0]), 0.05
    shape = (8, 6, 5)
    I, J, K = np.meshgrid(*[np.arange(s) for s in shape], indexing='ij')
    field = (1 + I + 0.5 * J + 0.25 * K).astype(np.float32)
    path = str(tmp_path / 'd.vdb')
    ln.write_vdb(path, {'density': field}, origin, h)
    assert [g['name'] for g in ln.list_vdb_grids(path)] == ['density']
    g = ln.read_vdb(path, 'density')
    np.testing.assert_array_equal(g['data'], field)
    M = g['index_to_local']
    np.testing.assert_allclose(M @ [0, 0, 0, 1], list(origin + h / 2) + [1], atol=1e-9)
    # a Volume object rotated 90 degrees about z and moved
    W = np.array([[0, -1, 0, 1.0], [1, 0, 0, 2.0], [0, 0, 1, 0.5], [0, 0, 0, 1]])
    idx = np.array([[1.5, 2.5, 3.0], [6.0, 0.2, 1.7]])
    pts = (W @ M @ np.c_[idx, np.ones(2)].T).T[:, :3]
    got = ln.sample_grid(g['data'], W @ M, pts, background=0.0)
    np.testing.assert_allclose(got, 1 + idx[:, 0] + 0.5 * idx[:, 1] + 0.25 * idx[:, 2], rtol=1e-5)
    far = ln.sample_grid(g['data'], W @ M, np.array([[50.0, 50, 50]]), background=0.125)
    assert far[0] == 0.125
    with pytest.raises(ValueError, match="no grid named 'temperature'.*density"):
        ln.read_vdb(path, 'temperature')
    with pytest.raises(OSError):
        ln.read_vdb(str(tmp_path / 'missing.vdb'))
    (tmp_path / 'junk.vdb').write_bytes(b'junk' * 10)
    with pytest.raises(OSError):
        ln.read_vdb(str(tmp_path / 'junk.vdb'))
    with pytest.raises(ValueError, match='singular'):
        ln.sample_grid(g['data'], np.zeros((4, 4)), pts)


def test_inclusion_on_the_bake_grid_and_open_inclusion_error(ln):
    """A cubic core voxelized on the host's grid has the core's volume; an open one is refused."""
    V, T = box([0, 0, 0], [0.4, 0.4, 0.4])
    g = ln.voxelize(V, T, voxel_size=0.02)
    Vc, Tc = box([0.1, 0.1, 0.1], [0.3, 0.3, 0.3])
    inc = ln.voxelize_on(Vc, Tc, g.origin, g.voxel_size, g.shape, require_closed=True)
    assert inc.shape == g.shape
    assert inc.solid.sum() * g.voxel_size ** 3 == pytest.approx(0.2 ** 3, rel=0.05)
    assert (inc.solid <= g.solid).all()
    with pytest.raises(ValueError, match='not closed'):
        ln.voxelize_on(Vc, Tc[:-2], g.origin, g.voxel_size, g.shape, require_closed=True)
