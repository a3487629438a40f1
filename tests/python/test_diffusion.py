"""bake under model DIFFUSION (issue 11, docs/model.md "Diffusion model") through the module: a back-lit
slab against the closed form of the diffusion equation with the Robin boundary, both backends, and the
result contract."""
import numpy as np
import pytest

SA, SS, ETA, E = 30.0, 1000.0, 1.4, 5.0  # sigma_a, sigma_s' (1/m), IOR, sun irradiance (W/m^2)


def _box(lo, hi):
    lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    v = np.array([[hi[0] if c & 1 else lo[0], hi[1] if c & 2 else lo[1], hi[2] if c & 4 else lo[2]]
                  for c in range(8)], np.float32)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    return v, f


def _fresnel_t(eta, cos_i=1.0):
    sin2_t = (1 - cos_i * cos_i) / eta ** 2
    cos_t = np.sqrt(1 - sin2_t)
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 1 - 0.5 * (rs * rs + rp * rp)


def _slab(thickness, z0, sa=SA, eta=ETA):
    """R and T of -D phi'' + sigma_a phi = delta(z - z0) on [0, thickness] with phi = 2AD|phi'| at both
    faces: the Green's function u1(min) u2(max) / (D W), exitance phi / (2A) (diffusion.h)."""
    fdr = -1.440 / eta ** 2 + 0.710 / eta + 0.668 + 0.0636 * eta
    A = (1 + fdr) / (1 - fdr)
    D = 1 / (3 * (sa + SS))
    k, zb = np.sqrt(sa / D), 2 * A * D
    u1 = lambda z: np.sinh(k * z) + k * zb * np.cosh(k * z)  # noqa: E731
    u2 = lambda z: np.sinh(k * (thickness - z)) + k * zb * np.cosh(k * (thickness - z))  # noqa: E731
    W = k * u2(0) + u1(0) * (k * np.cosh(k * thickness) + k * k * zb * np.sinh(k * thickness))
    return u1(0) * u2(z0) / (D * W) / (2 * A), u1(z0) * u2(thickness) / (D * W) / (2 * A)


def _bake(ln, backend, **kw):
    v, f = _box([0, 0, 0], [0.048, 0.048, 0.010])
    sun = ln.Light(type='SUN', direction=[0, 0, -1], strength=E)
    medium = ln.Medium(sigma_t=SA + SS, albedo=SS / (SA + SS), ior=ETA)
    params = ln.BakeParams(model='diffusion', resolution=64, backend=backend, threads=1, **kw)
    points = np.array([[0.024, 0.024, 0.010], [0.024, 0.024, 0.0]], np.float32)
    return ln.bake(v, f, [sun], [medium], params, points=points)


@pytest.mark.parametrize('backend', ['cpu', 'gpu'])
def test_back_lit_slab_matches_the_closed_form(ln, backend):
    if backend == 'gpu':
        try:
            ln.gpu_info()
        except RuntimeError as e:
            pytest.skip(f'no GPU context: {e}')
    r = _bake(ln, backend, return_volume=True)
    L = r['radiance']
    assert L.shape == (2, 3) and np.isfinite(L).all() and (L > 0).all()
    g = r['grid']
    medium = g.solid | g.surface
    ks = np.nonzero(medium[g.shape[0] // 2, g.shape[1] // 2])[0]
    top = g.origin[2] + (ks.max() + 1) * g.voxel_size
    bottom = g.origin[2] + ks.min() * g.voxel_size
    # The bake adds the walk-cap absorption floor b sigma_t to sigma_a, and its boundary is
    # index-matched whatever the medium's IOR (diffusion_stage.h, bake_stage_settings): A and Ft of eta 1.
    sa = SA + ln.calibrated_params()['absorption_floor'] * (SA + SS)
    # The discrete slab spans whole voxels; the texels land on the mesh's top face, inside the top voxel.
    # The bake's sources sit at Cycles' cosine-entry depth, 2 / (3 sigma_t') (DiffusionMedium::cosine_entry).
    R, T = _slab(top - bottom, (top - 0.010) + (2.0 / 3.0) / (sa + SS), sa, eta=1.0)
    S = _fresnel_t(1.0) * E
    np.testing.assert_allclose(L[0], S * R / np.pi, rtol=0.02)  # lit face: reflection
    np.testing.assert_allclose(L[1], S * T / np.pi, rtol=0.02)  # far face: transmission
    assert (r['volume'][~medium] == 0).all() and (r['paths'][~medium] == 0).all()
    assert (r['paths'][medium] >= 0).all()  # the fluence


def test_backends_agree(ln):
    cpu = _bake(ln, 'cpu')['radiance']
    try:
        ln.gpu_info()
    except RuntimeError:
        pytest.skip('no GPU context')
    gpu = _bake(ln, 'gpu')['radiance']
    # Each solves to the bake's 1e-3 residual by its own method (CG in double refinement, float
    # V-cycles). Measured under the index-matched boundary: lit face 5e-4 apart, far face (5 % of
    # the lit one) 4e-3, each within 0.3 % of the closed form of the test above.
    np.testing.assert_allclose(gpu, cpu, rtol=5e-3)
    with pytest.raises(ValueError, match="'paper', 'calibrated' or 'diffusion'"):
        ln.BakeParams(model='exact')


def test_diffusion_state_warm_starts_the_next_frame(ln):
    """A live preview's per-object DiffusionState: the second frame on the same grid starts from the
    first frame's fluence (warm), needs no more iterations than a cold solve, and gives the cold
    solve's radiance to within the solver tolerance; so does a frame on another grid (a deforming
    mesh refits its grid), from the nearest previous voxel; other channels start cold."""
    v, f = _box([0, 0, 0], [0.048, 0.048, 0.010])
    medium = ln.Medium(sigma_t=SA + SS, albedo=SS / (SA + SS), ior=ETA)
    params = ln.BakeParams(model='diffusion', resolution=48, threads=1)
    state = ln.DiffusionState()
    assert state.frames == 0 and not state.warm

    def sun(e):
        return [ln.Light(type='SUN', direction=[0.1, 0, -1], strength=e)]
    ln.bake(v, f, sun(E), [medium], params, diffusion_state=state)
    assert state.frames == 1 and not state.warm
    cold_iterations = state.iterations
    warm = ln.bake(v, f, sun(1.03 * E), [medium], params, diffusion_state=state)['radiance']
    assert state.frames == 2 and state.warm and state.iterations <= cold_iterations
    cold = ln.bake(v, f, sun(1.03 * E), [medium], params)['radiance']
    np.testing.assert_allclose(warm, cold, rtol=2e-3)
    other_grid = ln.BakeParams(model='diffusion', resolution=40, threads=1)
    moved = ln.bake(v, f, sun(E), [medium], other_grid, diffusion_state=state)['radiance']
    assert state.frames == 3 and state.warm
    np.testing.assert_allclose(moved, ln.bake(v, f, sun(E), [medium], other_grid)['radiance'], rtol=2e-3)
    colour = ln.Medium(sigma_t=[SA + SS, 2 * (SA + SS), 3 * (SA + SS)], albedo=SS / (SA + SS), ior=ETA)
    ln.bake(v, f, sun(E), [colour], other_grid, diffusion_state=state)
    assert state.frames == 4 and not state.warm
    with pytest.raises((TypeError, ValueError), match='DiffusionState'):
        ln.bake(v, f, sun(E), [medium], params, diffusion_state=object())
