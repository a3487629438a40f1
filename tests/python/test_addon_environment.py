"""World lighting as K suns (addon/environment.py, issue 14): the equirectangular convention, energy
conservation, rotation, black worlds and bad maps. Pure numpy: no Blender, no engine."""
import importlib.util
import math
import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_spec = importlib.util.spec_from_file_location('lucent_environment', os.path.join(ROOT, 'addon', 'environment.py'))
env = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(env)


def sphere_normals(n=4000, seed=3):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def irradiance(lights, normals):
    """Irradiance per normal from (towards, E) suns: sum_k E_k max(0, n . towards_k), channel 0."""
    D = np.array([d for d, _ in lights])
    E = np.array([e[0] for _, e in lights])
    return (np.maximum(normals @ D.T, 0.0) * E).sum(1)


def test_solid_angles_cover_the_sphere():
    for h, w in ((1, 1), (8, 16), (33, 70)):
        assert env.pixel_solid_angles(h, w).sum() * w == pytest.approx(4 * math.pi, rel=1e-12)


def test_uv_round_trip():
    d = env.pixel_directions(16, 32)
    for r, c in ((0, 0), (7, 5), (15, 31), (8, 16)):
        u, v = env.direction_to_uv(d[r, c])
        assert u == pytest.approx((c + 0.5) / 32, abs=1e-9)
        assert v == pytest.approx((r + 0.5) / 16, abs=1e-9)
    # Blender's orientation: the image centre faces +X, u = 0.25 faces +Y, the top row faces +Z.
    assert env.direction_to_uv((1, 0, 0)) == pytest.approx((0.5, 0.5))
    assert env.direction_to_uv((0, 1, 0)) == pytest.approx((0.25, 0.5))
    assert env.direction_to_uv((0, 0, 1))[1] == pytest.approx(1.0)


@pytest.mark.parametrize('count', [8, 32, 128])
def test_constant_world_conserves_irradiance_on_a_sphere(count):
    L = 0.7
    img = np.full((64, 128, 3), L)
    lights = env.median_cut(img, count)
    assert len(lights) == count
    total = sum(e for _, e in lights)
    np.testing.assert_allclose(total, 4 * math.pi * L, rtol=1e-12)  # the integral of L over the sphere
    # A surface under a uniform world of radiance L receives pi L; averaged over a sphere's normals the
    # suns give sum E / 4, the same: within 2 % (the average here is over sampled normals).
    e = irradiance(lights, sphere_normals())
    assert e.mean() == pytest.approx(math.pi * L, rel=0.02)


def test_more_lights_approximate_the_world_better_pointwise():
    img = np.full((64, 128, 3), 1.0)
    n = sphere_normals()
    worst = [np.abs(irradiance(env.median_cut(img, k), n) / math.pi - 1).max() for k in (8, 32, 128)]
    assert worst[0] > worst[1] > worst[2]
    assert worst[2] < 0.05


def sun_disc_map(direction, h=64, w=128, radius=0.1, sky=0.05, sun=500.0):
    d = env.pixel_directions(h, w)
    t = np.asarray(direction, float) / np.linalg.norm(direction)
    img = np.full((h, w, 3), sky)
    img[np.arccos(np.clip(d @ t, -1, 1)) < radius] = sun
    return img


def test_a_bright_disc_becomes_the_brightest_light():
    t = np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5])
    lights = env.world_lights(sun_disc_map(t), 32)
    towards = -np.array(lights[0]['direction'])
    assert np.degrees(np.arccos(np.clip(towards @ t, -1, 1))) < 6.0
    assert lights[0]['type'] == 'SUN' and lights[0]['strength'] > 10 * lights[-1]['strength']


def test_rotating_the_environment_moves_the_lit_side():
    # Rolling the map by a quarter of its width turns the world 90 degrees about +Z.
    img = sun_disc_map((1.0, 0.0, 0.3))
    a = -np.array(env.world_lights(img, 16)[0]['direction'])
    b = -np.array(env.world_lights(np.roll(img, -32, axis=1), 16)[0]['direction'])
    assert a[0] > 0.8 and abs(a[1]) < 0.2
    assert b[1] > 0.8 and abs(b[0]) < 0.2  # now from +Y: the other side of the object is lit


def test_black_world_gives_no_light():
    assert env.world_lights(np.zeros((16, 32, 3)), 8) == []
    assert env.median_cut(np.zeros((16, 32, 4)), 8) == []


def test_colour_is_carried_per_channel():
    img = np.zeros((32, 64, 3))
    img[..., 0] = 2.0
    img[..., 2] = 0.5
    lights = env.world_lights(img, 8)
    for li in lights:
        assert li['color'] == pytest.approx((1.0, 0.0, 0.25))
    np.testing.assert_allclose(sum(li['strength'] for li in lights), 4 * math.pi * 2.0, rtol=1e-12)


@pytest.mark.parametrize('bad', [np.zeros((4, 4)), np.full((4, 8, 3), np.nan), -np.ones((4, 8, 3)),
                                 np.zeros((0, 8, 3))])
def test_bad_maps_are_refused(bad):
    with pytest.raises(env.EnvironmentMapError):
        env.median_cut(bad, 8)


def test_count_must_be_positive():
    with pytest.raises(env.EnvironmentMapError):
        env.median_cut(np.ones((4, 8, 3)), 0)
