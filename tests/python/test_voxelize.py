"""lucent_native.voxelize: the grid convention, dtypes, real meshes against an independent reference,
and bad input."""
import os

import numpy as np
import pytest


def box(lo, hi):
    lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    V = np.array([[hi[0] if c & 1 else lo[0], hi[1] if c & 2 else lo[1], hi[2] if c & 4 else lo[2]]
                  for c in range(8)], np.float32)
    F = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    return V, F


def centres(g):
    """World-space voxel centres of a Grid, shape (nx, ny, nz, 3), by the documented convention."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in g.shape], indexing='ij'), -1)
    return np.asarray(g.origin) + (idx + 0.5) * g.voxel_size


def parity_reference(V, F, origin, h, shape):
    """Independent inside test at voxel centres: count crossings of the +z ray from each centre with
    every triangle (barycentric test in float64, centres nudged off shared edges). Closed meshes only."""
    V = V.astype(np.float64)
    nx, ny, nz = shape
    xs = origin[0] + (np.arange(nx) + 0.5) * h + 1.7e-7 * h
    ys = origin[1] + (np.arange(ny) + 0.5) * h + 3.1e-7 * h
    zs = origin[2] + (np.arange(nz) + 0.5) * h
    X, Y = np.meshgrid(xs, ys, indexing='ij')
    crossings = np.zeros((nx, ny, nz), np.int32)
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    for a, b, c in zip(A, B, C):
        i0, i1 = np.searchsorted(xs, min(a[0], b[0], c[0])), np.searchsorted(xs, max(a[0], b[0], c[0]))
        j0, j1 = np.searchsorted(ys, min(a[1], b[1], c[1])), np.searchsorted(ys, max(a[1], b[1], c[1]))
        if i0 >= i1 or j0 >= j1:
            continue
        px, py = X[i0:i1, j0:j1], Y[i0:i1, j0:j1]
        d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if d == 0:
            continue
        l1 = ((b[1] - c[1]) * (px - c[0]) + (c[0] - b[0]) * (py - c[1])) / d
        l2 = ((c[1] - a[1]) * (px - c[0]) + (a[0] - c[0]) * (py - c[1])) / d
        l3 = 1 - l1 - l2
        hit = (l1 >= 0) & (l2 >= 0) & (l3 >= 0)
        z = l1 * a[2] + l2 * b[2] + l3 * c[2]
        crossings[i0:i1, j0:j1] += hit[..., None] & (zs[None, None, :] > z[..., None])
    return crossings % 2 == 1


def test_shapes_dtypes_and_convention(ln):
    V, F = box([0.1, 0.2, 0.3], [0.9, 0.6, 0.5])
    g = ln.voxelize(V, F, resolution=16, margin=2)
    solid, surface = np.asarray(g.solid), np.asarray(g.surface)
    assert solid.dtype == np.bool_ and surface.dtype == np.bool_
    assert solid.shape == surface.shape == g.shape == (20, 12, 8)
    assert np.asarray(g.origin).shape == (3,)
    assert g.voxel_size == pytest.approx(0.8 / 16)
    assert g.closed and g.inside_test == 'parity'
    # Voxel (i,j,k) spans origin + [i, i+1) * h: solid exactly where the centre is in the box.
    c = centres(g)
    inside = np.all((c > [0.1, 0.2, 0.3]) & (c < [0.9, 0.6, 0.5]), axis=-1)
    assert (solid == inside).all()
    # The margin leaves two empty layers on every side; a face lying exactly on the face between
    # layers 17 and 18 belongs to voxel 18 ([i, i+1) ownership), so only the last layer is clean there.
    assert surface.any() and not surface[:2].any() and not surface[-1].any()
    assert surface[:, :, 2].any() and not surface[:, :, :2].any()
    assert not (solid & ~inside).any()


def test_inside_modes_and_voxel_size(ln):
    V, F = box([0, 0, 0], [1, 1, 1])
    for mode in ('auto', 'parity', 'vote', 'winding'):
        g = ln.voxelize(V, F, voxel_size=0.1, margin=1, inside=mode)
        assert g.shape == (12, 12, 12)
        assert np.asarray(g.solid).sum() == 1000, mode
        assert g.inside_test == ('parity' if mode == 'auto' else mode)


def test_bunny_matches_independent_parity(ln, mesh_dir, read_ply):
    V, F = read_ply(os.path.join(mesh_dir, 'bunny.ply'))
    g = ln.voxelize(V, F, resolution=48)
    assert g.closed and g.inside_test == 'parity'
    mine = np.asarray(g.solid)
    ref = parity_reference(V, F, np.asarray(g.origin, float), float(g.voxel_size), mine.shape)
    iou = (mine & ref).sum() / (mine | ref).sum()
    assert iou >= 0.97, iou
    assert (mine ^ ref).sum() <= 10  # exact arithmetic against float64: only ties may differ


# The teapot has boundary edges (used once): Auto votes. The dragon's non-manifold edges are all
# used an even number of times: Auto keeps exact parity.
@pytest.mark.parametrize('name,closed,test', [('teapot.ply', False, 'vote'), ('dragon_100k.ply', False, 'parity')])
def test_open_and_holed_meshes_give_sensible_solids(ln, mesh_dir, read_ply, name, closed, test):
    V, F = read_ply(os.path.join(mesh_dir, name))
    g = ln.voxelize(V, F, resolution=64)
    solid, surface = np.asarray(g.solid), np.asarray(g.surface)
    assert g.closed == closed and g.inside_test == test
    assert 0.05 < solid.mean() < 0.6
    # Solid voxels are enclosed: none touch the empty margin, and almost every solid voxel that is
    # not a surface voxel has only solid or surface 6-neighbours.
    assert not solid[0].any() and not solid[-1].any()
    interior = solid & ~surface
    mask = solid | surface
    neighbours_ok = np.ones_like(interior)
    for ax in range(3):
        for s in (1, -1):
            neighbours_ok &= np.roll(mask, s, axis=ax)
    # (Across a hole the solid ends where there is no triangle, so a few are allowed.)
    assert (interior & ~neighbours_ok).sum() <= 0.005 * interior.sum()


def test_winding_agrees_with_vote_on_the_teapot(ln, mesh_dir, read_ply):
    V, F = read_ply(os.path.join(mesh_dir, 'teapot.ply'))
    a = np.asarray(ln.voxelize(V, F, resolution=32, inside='vote').solid)
    b = np.asarray(ln.voxelize(V, F, resolution=32, inside='winding').solid)
    assert (a & b).sum() / (a | b).sum() > 0.98


def test_progress_and_cancel(ln):
    V, F = box([0, 0, 0], [1, 1, 1])
    seen = []
    ln.voxelize(V, F, resolution=16, progress=lambda f: seen.append(f))
    assert seen and seen[-1] == 1.0 and all(0 <= f <= 1 for f in seen)
    with pytest.raises(ln.Cancelled):
        ln.voxelize(V, F, resolution=16, progress=lambda f: True)


V0 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
F0 = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32)


def _nan():
    v = V0.copy()
    v[1, 0] = np.nan
    return v


def _index(i):
    f = F0.copy()
    f[0, 0] = i
    return f


@pytest.mark.parametrize('kwargs,exc,words', [
    (dict(vertices=_nan(), triangles=F0), ValueError, 'NaN'),
    (dict(vertices=V0, triangles=_index(4)), ValueError, 'outside'),
    (dict(vertices=V0, triangles=_index(-1)), ValueError, 'outside'),
    (dict(vertices=np.zeros((0, 3), np.float32), triangles=np.zeros((0, 3), np.int32)), ValueError, 'empty'),
    (dict(vertices=np.zeros((4, 2), np.float32), triangles=F0), ValueError, 'shape'),
    (dict(vertices=np.zeros((4, 3), np.float32), triangles=F0), ValueError, 'zero extent'),
    (dict(vertices=V0, triangles=F0, resolution=3), ValueError, 'resolution'),
    (dict(vertices=V0, triangles=F0, resolution=100000), ValueError, 'resolution'),
    (dict(vertices=V0, triangles=F0, voxel_size=float('nan')), ValueError, 'voxel_size'),
    (dict(vertices=V0, triangles=F0, voxel_size=1e-9), MemoryError, 'budget'),
    (dict(vertices=V0, triangles=F0, resolution=512, memory_budget=1e6), MemoryError, 'budget'),
    (dict(vertices=V0, triangles=F0, margin=-1), ValueError, 'margin'),
    (dict(vertices=V0, triangles=F0, inside='nope'), ValueError, 'inside'),
])
def test_bad_input_raises_with_a_message(ln, kwargs, exc, words):
    with pytest.raises(exc) as e:
        ln.voxelize(**kwargs)
    assert words in str(e.value), str(e.value)
