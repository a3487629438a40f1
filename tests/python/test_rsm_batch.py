"""render_rsm_batch (issue 14): every light's map at once, the same texels as render_rsm light by light;
and the world's suns, through the engine's maps, put the analytic flux of a uniform world on a sphere."""
import importlib.util
import math
import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_spec = importlib.util.spec_from_file_location('lucent_environment', os.path.join(ROOT, 'addon', 'environment.py'))
env = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(env)


def uv_sphere(r, rings):
    th = np.pi * np.arange(rings + 1) / rings
    ph = 2 * np.pi * np.arange(2 * rings) / (2 * rings)
    v = np.stack([np.outer(np.sin(th), np.cos(ph)), np.outer(np.sin(th), np.sin(ph)),
                  np.outer(np.cos(th), np.ones_like(ph))], -1).reshape(-1, 3) * r
    m = 2 * rings
    i, j = np.meshgrid(np.arange(rings), np.arange(m), indexing='ij')
    a, b = i * m + j, i * m + (j + 1) % m
    t = np.stack([np.stack([a, a + m, b], -1), np.stack([b, a + m, b + m], -1)], 2).reshape(-1, 3)
    return v.astype(np.float32), t.astype(np.int32)


def engine_lights(lights):
    return [{k: v for k, v in li.items() if k != 'name'} for li in lights]


def test_batch_equals_render_rsm_light_by_light(ln):
    v, t = uv_sphere(0.05, 24)
    g = ln.voxelize(v, t, resolution=48)
    img = np.full((32, 64, 3), 0.5)
    img[20:23, 40:43] = 80.0  # a small sun in a faint sky
    lights = engine_lights(env.world_lights(img, 16))
    lights += [{'type': 'POINT', 'position': (0.08, 0.0, 0.01), 'strength': 2.0},
               {'type': 'SPOT', 'position': (0.0, 0.07, 0.0), 'direction': (0.0, -1.0, 0.0), 'spot_angle': 0.9,
                'spot_blend': 0.3},
               {'type': 'AREA', 'position': (0.0, 0.0, 0.07), 'direction': (0.0, 0.0, -1.0), 'area_u': (0.02, 0, 0),
                'area_v': (0, 0.02, 0), 'area_samples': 2}]
    for threads in (1, 2):
        batch = ln.render_rsm_batch(v, t, lights, g.origin, g.voxel_size, g.shape, factor=2, threads=threads)
        assert len(batch) == len(lights)
        for li, got in zip(lights, batch):
            one = ln.render_rsm(v, t, li, g.origin, g.voxel_size, g.shape, factor=2)
            assert set(got) == set(one) and len(one['flux']) > 100
            for k in one:
                assert got[k].dtype == one[k].dtype and np.array_equal(got[k], one[k]), (li['type'], k)


@pytest.mark.parametrize('count', [8, 32, 128])
def test_constant_world_puts_the_analytic_flux_on_a_sphere(ln, count):
    # A sphere of radius R in a uniform world of radiance L receives irradiance pi L over its whole area:
    # flux 4 pi^2 R^2 L. The suns' maps (their texels' flux, E times the lit cross-section) must add up to
    # it within 2 %: the median cut's energies, the sun units (units.py) and the maps' coverage together.
    R, L = 0.05, 0.7
    v, t = uv_sphere(R, 48)
    g = ln.voxelize(v, t, resolution=64)
    lights = engine_lights(env.world_lights(np.full((64, 128, 3), L), count))
    assert len(lights) == count
    maps = ln.render_rsm_batch(v, t, lights, g.origin, g.voxel_size, g.shape, factor=2)
    flux = sum(float(m['flux'][:, 0].astype(np.float64).sum()) for m in maps)
    assert flux == pytest.approx(4 * math.pi ** 2 * R ** 2 * L, rel=0.02)


def test_batch_validation(ln):
    v, t = uv_sphere(0.05, 8)
    g = ln.voxelize(v, t, resolution=16)
    assert ln.render_rsm_batch(v, t, [], g.origin, g.voxel_size, g.shape) == []
    with pytest.raises(ValueError):
        ln.render_rsm_batch(v, t, {'type': 'SUN'}, g.origin, g.voxel_size, g.shape)
    with pytest.raises(ValueError):
        ln.render_rsm_batch(v, t, [{'type': 'SUN'}], g.origin, g.voxel_size, g.shape, factor=0)
    with pytest.raises(ValueError):
        ln.render_rsm_batch(v, t, [{'type': 'SUN', 'strength': -1.0}], g.origin, g.voxel_size, g.shape)
