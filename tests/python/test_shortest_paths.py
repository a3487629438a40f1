"""shortest_paths against scipy's Dijkstra on the same graph, input validation, dtypes and shapes."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.csgraph as cg


def grid_graph(sigma, mask, h, conn):
    """CSR of the voxel graph with one extra node (a super-source), edge cost |step| h (s_a+s_b)/2."""
    n = sigma.shape
    idx = np.arange(sigma.size).reshape(n)
    R, C, W = [], [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                k = abs(dx) + abs(dy) + abs(dz)
                if k == 0 or (conn == 6 and k > 1) or (conn == 18 and k > 2):
                    continue
                a = tuple(slice(max(0, -d), n[i] - max(0, d)) for i, d in enumerate((dx, dy, dz)))
                b = tuple(slice(max(0, d), n[i] - max(0, -d)) for i, d in enumerate((dx, dy, dz)))
                ok = mask[a] & mask[b]
                R.append(idx[a][ok])
                C.append(idx[b][ok])
                W.append((np.sqrt(k) * h * (sigma[a] + sigma[b]) / 2)[ok])
    return R, C, W


def scipy_paths(sigma, seeds, mask, h, conn):
    """Multi-source Dijkstra through a super-source whose edges carry the seeds (shifted >= 0)."""
    N = sigma.size
    R, C, W = grid_graph(sigma.astype(np.float64), mask, h, conn)
    src = np.flatnonzero(np.isfinite(seeds).ravel() & mask.ravel())
    lo = seeds.ravel()[src].min()
    R.append(np.full(src.size, N))
    C.append(src)
    W.append(seeds.ravel()[src].astype(np.float64) - lo + 1e-300)  # scipy drops explicit zeros
    G = sp.csr_matrix((np.concatenate(W), (np.concatenate(R), np.concatenate(C))), shape=(N + 1, N + 1))
    d = cg.dijkstra(G, directed=True, indices=N)[:N] + lo
    d[~mask.ravel()] = np.inf
    return d.reshape(sigma.shape)


@pytest.mark.parametrize('seed', range(5))
def test_equals_scipy_dijkstra_on_random_heterogeneous_fields(ln, seed):
    rng = np.random.default_rng(100 + seed)
    shape = tuple(int(x) for x in rng.integers(5, 20, 3))
    sigma = rng.uniform(0.01, 8.0, shape).astype(np.float32)
    if seed == 4:
        sigma[rng.random(shape) < 0.2] = 0.0  # zero extinction in places
    mask = rng.random(shape) < 0.8
    seeds = np.full(shape, np.inf, np.float32)
    pick = rng.random(shape) < 0.03
    seeds[pick] = rng.uniform(-5, 4, pick.sum())  # negative seeds
    h = float(rng.uniform(1e-3, 0.2))
    for conn in (6, 18, 26):
        got = np.asarray(ln.shortest_paths(sigma, seeds, h, connectivity=conn, mask=mask))
        ref = scipy_paths(sigma, seeds, mask, h, conn)
        assert np.array_equal(np.isfinite(got), np.isfinite(ref)), f'reachability differs at conn {conn}'
        fin = np.isfinite(ref)
        err = np.abs(got[fin] - ref[fin]) / np.maximum(np.abs(ref[fin]), 1.0)
        assert err.max() <= 1e-5, (conn, err.max())


def test_channels_are_solved_independently(ln):
    rng = np.random.default_rng(3)
    shape = (12, 9, 10)
    sigma = rng.uniform(0.1, 3, shape + (3,)).astype(np.float32)
    seeds = np.full(shape + (3,), np.inf, np.float32)
    seeds[0, :, :, :] = rng.uniform(0, 1, (9, 10, 3))
    both = np.asarray(ln.shortest_paths(sigma, seeds, 0.05))
    assert both.shape == shape + (3,) and both.dtype == np.float32
    for c in range(3):
        one = np.asarray(ln.shortest_paths(sigma[..., c], seeds[..., c], 0.05))
        np.testing.assert_array_equal(both[..., c], one)


def test_dtypes_and_shapes(ln):
    shape = (6, 7, 8)
    sigma = np.ones(shape)  # float64 is accepted and converted
    seeds = np.full(shape, np.inf)
    seeds[0, 0, 0] = 0
    out = np.asarray(ln.shortest_paths(sigma, seeds, 0.1, mask=np.ones(shape, np.uint8)))
    assert out.dtype == np.float32 and out.shape == shape
    assert out[0, 0, 0] == 0 and np.isfinite(out).all()
    # A Fortran-ordered array gives the same answer (converted to C order, not misread).
    f = np.asarray(ln.shortest_paths(np.asfortranarray(sigma), np.asfortranarray(seeds), 0.1))
    np.testing.assert_array_equal(f, out)
    # Everything unreachable: all +inf, no error.
    none = np.asarray(ln.shortest_paths(sigma, np.full(shape, np.inf), 0.1))
    assert np.isinf(none).all()
    # The cutoff leaves voxels past it at +inf.
    cut = np.asarray(ln.shortest_paths(sigma, seeds, 0.1, connectivity=6, cutoff=0.35))
    assert np.isinf(cut[5, 0, 0]) and cut[3, 0, 0] == pytest.approx(0.3, rel=1e-6)


@pytest.mark.parametrize('kwargs,message', [
    (dict(sigma=np.full((4, 4, 4), -1, np.float32)), 'sigma'),
    (dict(sigma=np.full((4, 4, 4), np.nan, np.float32)), 'sigma'),
    (dict(seeds=np.full((4, 4, 4), np.nan, np.float32)), 'seeds'),
    (dict(seeds=np.full((4, 4, 4), -np.inf, np.float32)), 'seeds'),
    (dict(seeds=np.zeros((4, 4, 5), np.float32)), 'shape'),
    (dict(connectivity=8), 'connectivity'),
    (dict(voxel_size=0.0), 'voxel_size'),
    (dict(voxel_size=np.nan), 'voxel_size'),
    (dict(mask=np.ones((4, 4), bool)), 'mask'),
    (dict(sigma=np.ones((4, 4), np.float32), seeds=np.zeros((4, 4), np.float32)), 'shape'),
    (dict(sigma=np.array([['a']])), 'sigma'),
    (dict(cutoff=float('nan')), 'cutoff'),
    (dict(backend='tpu'), 'backend'),
])
def test_bad_input_raises_value_error_with_a_message(ln, kwargs, message):
    args = dict(sigma=np.ones((4, 4, 4), np.float32), seeds=np.zeros((4, 4, 4), np.float32), voxel_size=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        ln.shortest_paths(args.pop('sigma'), args.pop('seeds'), args.pop('voxel_size'), **args)


def test_progress_callback_can_cancel(ln):
    shape = (64, 64, 64)
    seeds = np.full(shape, np.inf, np.float32)
    seeds[0] = 0
    seen = []

    def progress(fraction):
        seen.append(fraction)
        return True  # cancel at the first report

    with pytest.raises(ln.Cancelled):
        ln.shortest_paths(np.ones(shape, np.float32), seeds, 0.1, progress=progress)
    assert seen and 0 <= seen[0] <= 1
