"""The typed boundary of issue 9: BakeParams' defaults and ranges (the Preview preset), the bound
Light / Medium / MediumSource types and their errors, and the engine-owned medium: each medium
source evaluated inside ln.bake equals the add-on's old Python computation (addon/media.py,
density_for) done by hand with the standalone functions on the bake's own grid."""
import math
import os
import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, os.path.join(ROOT, 'bench'))
import media_drift  # noqa: E402  (bar_mesh, bend)

RES = 24


def test_bake_params_defaults_are_the_preview_preset(ln):
    p = ln.BakeParams()
    assert (p.resolution, p.voxel_size, p.margin, p.rsm_factor, p.connectivity) == (64, 0.0, 1.0, 2, 18)
    assert math.isinf(p.cutoff) and p.channels == 3 and p.threads == 0 and p.return_volume is False
    assert p.model == ln.Model.DIFFUSION and p.backend == ln.Backend.CPU
    assert p.memory_budget == 4 << 30
    lim = ln.BakeParams.limits()
    assert lim['resolution'] == (4, 1024) and lim['rsm_factor'] == (1, 16)
    assert lim['connectivity'] == (6, 18, 26) and lim['channels'] == (1, 3)
    assert lim['model'] == ('PAPER', 'CALIBRATED', 'DIFFUSION') and lim['backend'] == ('CPU', 'GPU')
    # read/write attributes and string enums in any case
    q = ln.BakeParams(model='paper', backend='GPU', resolution=32)
    assert q.model == ln.Model.PAPER and q.backend == ln.Backend.GPU and q.resolution == 32
    q.model = 'Calibrated'
    assert q.model == ln.Model.CALIBRATED


def test_wrong_types_name_the_key_and_the_type(ln):
    cases = [
        (lambda: ln.BakeParams(resolution=7.5), r'BakeParams\.resolution.*float'),
        (lambda: ln.BakeParams(cutoff='big'), r'BakeParams\.cutoff.*str'),
        (lambda: ln.BakeParams(return_volume=1), r'BakeParams\.return_volume.*int'),
        (lambda: ln.BakeParams(model=3), r'BakeParams\.model.*int'),
        (lambda: ln.BakeParams(model='exact'), r'model'),
        (lambda: ln.BakeParams(colour=1), r"unknown BakeParams key 'colour'"),
        (lambda: ln.Light(strength='x'), r'Light\.strength.*str'),
        (lambda: ln.Light(direction=(0, 1)), r'Light\.direction.*tuple'),
        (lambda: ln.Light(area_samples=2.5), r'Light\.area_samples.*float'),
        (lambda: ln.Light(type='LASER'), r"light type 'LASER'"),
        (lambda: ln.Medium(sigma_t='red'), r'Medium\.sigma_t.*str'),
        (lambda: ln.Medium(ior=None), r'Medium\.ior.*NoneType'),
        (lambda: ln.MediumSource(kind='CLOUD'), r'MediumSource\.kind'),
        (lambda: ln.MediumSource(strength=[1]), r'MediumSource\.strength.*list'),
    ]
    for make, match in cases:
        with pytest.raises(ValueError, match=match):
            make()
    V, T = media_drift.bar_mesh(n=4)
    with pytest.raises(ValueError, match=r'lights\[0\].*dict'):
        ln.bake(V, T, [{'type': 'SUN'}], [ln.Medium()])
    with pytest.raises(ValueError, match=r'media\[1\].*dict'):
        ln.bake(V, T, [ln.Light()], [ln.Medium(), {'sigma_t': 1.0}])
    with pytest.raises(ValueError, match='medium must be a lucent_native.MediumSource'):
        ln.bake(V, T, [ln.Light()], [ln.Medium()], medium={'kind': 'NONE'})


def test_light_and_medium_attributes_round_trip(ln):
    l = ln.Light(type='SPOT', position=(1, 2, 3), direction=(0, 0, -1), color=(1, 0.5, 0.25), strength=2.0,
                 spot_angle=1.0, spot_blend=0.2, area_samples=3)
    assert l.type == 'SPOT' and l.position == (1, 2, 3) and l.color == (1, 0.5, 0.25) and l.area_samples == 3
    l.strength = 5
    assert l.strength == 5.0
    m = ln.Medium(sigma_t=50.0, albedo=(0.9, 0.8, 0.7), anisotropy=0.1, ior=1.3)
    assert m.sigma_t == (50.0, 50.0, 50.0) and m.albedo == pytest.approx((0.9, 0.8, 0.7))
    # the standalone model helpers take a Medium or, as before, a dict
    assert ln.calibrated_edge_sigma(m) == ln.calibrated_edge_sigma({'sigma_t': 50.0, 'albedo': (0.9, 0.8, 0.7),
                                                                     'anisotropy': 0.1, 'ior': 1.3})


# ---------------------------------------------------------------------------------------------
# The engine-owned medium against the add-on's old computation.

def _scene(ln):
    """A bar bent a quarter turn (deformed, world metres) with its straight rest pose, a sun and a
    medium; the bake's own grid as ln.voxelize gives it (what density_for voxelized)."""
    rest, T = media_drift.bar_mesh(L=1.0, w=0.1, n=20)
    V = media_drift.bend(rest.astype(np.float64), np.radians(60)).astype(np.float32)
    g = ln.voxelize(V, T, resolution=RES)
    return V, T, rest.astype(np.float32), g, g.solid | g.surface


def _bake(ln, V, T, src, channels=3):
    # The calibrated model: its shortest paths are exact for a given density, so two routes to the
    # same density give the same radiance to rounding (an iterative diffusion solve may stop an
    # iteration apart on a last-bit difference).
    params = ln.BakeParams(resolution=RES, return_volume=True, channels=channels, model='calibrated')
    light = ln.Light(type='SUN', direction=(0.3, -0.2, -1.0), strength=2.0)
    return ln.bake(V, T, [light], [ln.Medium(sigma_t=(30.0, 40.0, 60.0), albedo=0.9)], params, medium=src)


def _finish(dens, strength):
    return np.maximum(dens, 0.0) * np.float32(strength)


def _field(shape, channels, lo, hi, seed):
    """A smooth field with negative parts (clamped) over the box lo..hi, and its index_to_world."""
    rng = np.random.default_rng(seed)
    data = rng.uniform(-0.3, 2.0, shape + ((channels,) if channels == 3 else ())).astype(np.float32)
    h = (np.asarray(hi) - np.asarray(lo)) / (np.asarray(shape) - 1)
    M = np.diag(list(h) + [1.0])
    M[:3, 3] = lo
    return data, M


def _same_bake_from_density(ln, V, T, g, dens):
    """The old route: the hand-made density handed to the engine on the bake grid itself (sampled
    trilinearly at the voxel centres, so equal to float rounding)."""
    h = g.voxel_size
    M = np.diag([h, h, h, 1.0])
    M[:3, 3] = np.asarray(g.origin) + 0.5 * h
    return _bake(ln, V, T, ln.MediumSource(kind='WORLD_GRID', data=dens, index_to_world=M))


@pytest.mark.parametrize('channels', [1, 3])
def test_rest_field_matches_material_coords_and_sample_grid(ln, channels):
    V, T, rest, g, mask = _scene(ln)
    data, M = _field((12, 6, 6), channels, rest.min(0) - 0.02, rest.max(0) + 0.02, seed=channels)
    src = ln.MediumSource(kind='REST_FIELD', rest_vertices=rest, data=data, index_to_world=M, background=0.5,
                          strength=1.5)
    r = _bake(ln, V, T, src)
    coords = ln.material_coords(V, T, rest, g.origin, g.voxel_size, mask)['coords']
    vals = ln.sample_grid(data, M, coords[mask], background=0.5)
    want = np.ones(g.shape + ((3,) if channels == 3 else ()), np.float32)
    want[mask] = vals
    want = _finish(want, 1.5)
    assert r['grid'].shape == g.shape and np.allclose(r['grid'].origin, g.origin)
    np.testing.assert_array_equal(r['density'], want)
    assert (want[mask] == 0).any() and want[mask].max() > 1.5  # the clamp and the field both mattered
    old = _same_bake_from_density(ln, V, T, g, want)
    np.testing.assert_allclose(r['radiance'], old['radiance'], rtol=1e-5, atol=1e-12)


def test_vertex_field_matches_carry_vertex_field(ln):
    V, T, rest, g, mask = _scene(ln)
    values = np.stack([1 + rest[:, 0], 2 - rest[:, 0], 0.5 + 0 * rest[:, 0]], 1).astype(np.float32)
    r = _bake(ln, V, T, ln.MediumSource(kind='VERTEX_FIELD', values=values, strength=0.75))
    want = _finish(ln.carry_vertex_field(V, T, values, g.origin, g.voxel_size, mask, outside=1.0), 0.75)
    np.testing.assert_array_equal(r['density'], want)
    old = _same_bake_from_density(ln, V, T, g, want)
    np.testing.assert_allclose(r['radiance'], old['radiance'], rtol=1e-5, atol=1e-12)


def test_world_grid_matches_sample_grid_at_voxel_centres(ln):
    V, T, rest, g, mask = _scene(ln)
    lo, hi = V.min(0), V.max(0)
    data, M = _field((9, 9, 5), 1, lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), seed=7)  # covers part of it
    r = _bake(ln, V, T, ln.MediumSource(kind='WORLD_GRID', data=data, index_to_world=M, background=1.0))
    idx = np.argwhere(mask)
    vals = ln.sample_grid(data, M, g.origin + (idx + 0.5) * g.voxel_size, background=1.0)
    want = np.ones(g.shape, np.float32)
    want[mask] = vals
    np.testing.assert_array_equal(r['density'], _finish(want, 1.0))
    assert (want[mask] == 1.0).sum() > 10  # some voxels lie outside the field


def test_inclusions_set_their_ratio_and_an_open_one_is_named(ln):
    V, T, rest, g, mask = _scene(ln)
    c = V[np.argmin(np.abs(V[:, 0] - np.median(V[:, 0])))]  # a point of the bar near its middle
    Vi, Ti = media_drift.bar_mesh(L=0.2, w=0.06, n=2)
    Vi = (Vi - Vi.mean(0) + c).astype(np.float32)  # a small box centred there
    values = (1 + 0 * rest[:, 0]).astype(np.float32) * 2
    src = ln.MediumSource(kind='VERTEX_FIELD', values=values, strength=1.0,
                          inclusions=[(Vi, Ti, (0.25, 4.0, 9.0))])
    r = _bake(ln, V, T, src)
    want = ln.carry_vertex_field(V, T, values, g.origin, g.voxel_size, mask, outside=1.0)
    want = np.repeat(_finish(want, 1.0)[..., None], 3, axis=3)
    gi = ln.voxelize_on(Vi, Ti, g.origin, g.voxel_size, g.shape, require_closed=True)
    assert (gi.solid & mask).sum() > 5
    want[gi.solid & mask] = np.float32([0.25, 4.0, 9.0])
    np.testing.assert_array_equal(r['density'], want)
    # an open inclusion (its last two triangles removed) is refused, naming it
    bad = ln.MediumSource(inclusions=[(Vi, Ti, 1.0), (Vi, Ti[:-2], 1.0)])
    with pytest.raises(ValueError, match='inclusion 1.*not closed'):
        _bake(ln, V, T, bad)
    with pytest.raises(ValueError, match='inclusion 0.*no faces'):
        _bake(ln, V, T, ln.MediumSource(inclusions=[(Vi, np.zeros((0, 3), np.int32), 1.0)]))


def test_source_errors(ln):
    V, T, rest, g, mask = _scene(ln)
    with pytest.raises(ValueError, match='one row per bake vertex'):
        _bake(ln, V, T, ln.MediumSource(kind='VERTEX_FIELD', values=np.ones(len(V) - 1)))
    with pytest.raises(ValueError, match='rest_vertices'):
        _bake(ln, V, T, ln.MediumSource(kind='REST_FIELD', data=np.ones((2, 2, 2)), index_to_world=np.eye(4)))
    with pytest.raises(ValueError, match='strength'):
        _bake(ln, V, T, ln.MediumSource(strength=-1.0))
    with pytest.raises(ValueError, match='1 or 3 channels'):
        _bake(ln, V, T, ln.MediumSource(kind='WORLD_GRID', data=np.ones((2, 2, 2, 2)), index_to_world=np.eye(4)))
