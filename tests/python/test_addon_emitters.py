"""Emissive meshes as AREA lights (addon/emitters.py, issue 14): power kept, patches of equal power,
far-field irradiance, colour per triangle, bad input. Pure numpy: no Blender, no engine."""
import importlib.util
import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_spec = importlib.util.spec_from_file_location('lucent_emitters', os.path.join(ROOT, 'addon', 'emitters.py'))
em = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(em)
_spec = importlib.util.spec_from_file_location('lucent_units', os.path.join(ROOT, 'addon', 'units.py'))
units = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(units)


def grid_plane(n=8, size=0.2, z=0.0):
    """An n x n quad grid of side `size` in the plane z, facing +Z (2 n^2 triangles)."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    V = np.array([(x, y, z) for y in xs for x in xs], np.float64)
    F = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            F += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    return V, np.array(F)


@pytest.mark.parametrize('count', [1, 4, 16])
def test_power_is_kept_and_split_evenly(count):
    V, F = grid_plane()
    L = np.array([3.0, 2.0, 1.0])
    lights = em.mesh_lights(V, F, L, count)
    assert len(lights) == count
    total = sum(np.array(li['color']) * li['strength'] for li in lights)
    np.testing.assert_allclose(total, L * 0.2 * 0.2, rtol=1e-12)  # sum of L A
    s = np.array([li['strength'] for li in lights])
    assert s.max() <= 1.01 * s.min()  # equal patches of a uniform plane
    for li in lights:
        assert li['type'] == 'AREA'
        np.testing.assert_allclose(li['direction'], (0, 0, 1), atol=1e-12)
        # The square's area is the patch's.
        assert 4 * np.linalg.norm(li['area_u']) * np.linalg.norm(li['area_v']) == pytest.approx(0.04 / count)


def test_far_field_irradiance_matches_the_emitter():
    V, F = grid_plane()
    L = np.array([1.0, 1.0, 1.0])
    d = 5.0
    for count in (1, 8):
        E = sum(units.irradiance(li, (0.0, 0.0, d), (0.0, 0.0, -1.0))[0] for li in em.mesh_lights(V, F, L, count))
        assert E == pytest.approx(1.0 * 0.04 / d ** 2, rel=2e-3)  # L A / d^2 on the axis, far away
        # Behind the emitter nothing arrives (one-sided, as Cycles' emission seen from the back face).
        E_back = sum(units.irradiance(li, (0.0, 0.0, -d), (0.0, 0.0, 1.0))[0] for li in em.mesh_lights(V, F, L, count))
        assert E_back == 0.0


def test_per_triangle_radiance_and_dark_faces():
    V, F = grid_plane(n=4)
    L = np.zeros((len(F), 3))
    L[:8] = (0.0, 5.0, 0.0)  # the first half of the rows glow green, the rest is dark
    lights = em.mesh_lights(V, F, L, 4)
    assert all(li['color'] == pytest.approx((0.0, 1.0, 0.0)) for li in lights)
    areas, _, centres = em.triangle_frames(V, F)
    assert sum(li['strength'] for li in lights) == pytest.approx(5.0 * areas[:8].sum())
    y_lit = centres[:8, 1].max()
    assert all(li['position'][1] <= y_lit + 1e-12 for li in lights)  # lights sit on the glowing part


def test_nothing_emits():
    V, F = grid_plane(n=2)
    assert em.mesh_lights(V, F, (0.0, 0.0, 0.0), 4) == []


@pytest.mark.parametrize('args', [
    (np.zeros((4, 2)), np.zeros((1, 3), int), (1, 1, 1), 4),
    (np.zeros((3, 3)), np.array([[0, 1, 3]]), (1, 1, 1), 4),
    (np.full((3, 3), np.nan), np.array([[0, 1, 2]]), (1, 1, 1), 4),
    (np.eye(3), np.array([[0, 1, 2]]), (-1, 1, 1), 4),
    (np.eye(3), np.array([[0, 1, 2]]), (1, 1, 1), 0),
    (np.eye(3), np.array([[0, 1, 2]]), np.ones((2, 3)), 4),
])
def test_bad_input_is_refused(args):
    with pytest.raises(em.EmitterError):
        em.mesh_lights(*args)


def test_a_single_quad_is_split_into_the_lights_asked_for():
    # One quad (two triangles): the patches come from its subdivision, so a lamp made of one face
    # still has `count` lights spread over it, with its power and area kept.
    V = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    lights = em.mesh_lights(V, F, np.array([1.0, 1.0, 1.0]), 8)
    assert len(lights) == 8
    assert sum(li['strength'] for li in lights) == pytest.approx(0.04, rel=1e-12)
    assert sum(4 * np.linalg.norm(li['area_u']) * np.linalg.norm(li['area_v']) for li in lights) == pytest.approx(0.04)
    P = np.array([li['position'] for li in lights])
    assert np.ptp(P[:, 0]) > 0.09 and np.ptp(P[:, 1]) > 0.09  # spread over the quad, not two centroids
