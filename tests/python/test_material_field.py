"""addon/material_field.py without Blender: the vectorized BSSRDF conversion equals the scalar one
of materials.py point by point, and the density ratio follows a textured input (issue 12)."""

import math

import numpy as np
import pytest

from _addon import package

package(with_engine=False)
from lucent import material_field as F  # noqa: E402
from lucent import materials as M  # noqa: E402

CASES = [('RANDOM_WALK', (3, 4)), ('BURLEY', (3, 4)), ('RANDOM_WALK_FIXED_RADIUS', (3, 4)),
         ('RANDOM_WALK_SKIN', (4, 2)), ('RANDOM_WALK', (4, 2)), ('RANDOM_WALK', (5, 3))]


@pytest.mark.parametrize("method,version", CASES)
@pytest.mark.parametrize("textured_ior", [True, False])  # the skin factor's two paths (bisection, table)
def test_vectorized_conversion_matches_scalar(method, version, textured_ior):
    rng = np.random.default_rng(7)
    n = 400
    colour = rng.uniform(0.0, 1.0, (n, 3))
    colour[0] = (0.0, 0.5, 1.0)  # a black channel is opaque
    radius = rng.uniform(0.0, 2.0, (n, 3))
    g = rng.uniform(-0.5, 0.95, n)
    ior = rng.uniform(1.0, 2.0, n) if textured_ior else 1.33
    weight = rng.uniform(0.0, 1.0, n)
    weight[1] = 0.0  # no subsurface at this point
    if M.is_v4_principled(version):
        inputs = {'Base Color': colour, 'Subsurface Weight': weight, 'Subsurface Scale': 0.1,
                  'Subsurface Radius': radius, 'Subsurface IOR': ior, 'IOR': ior, 'Subsurface Anisotropy': g}
    else:
        inputs = {'Base Color': (0.2, 0.3, 0.4, 1.0), 'Subsurface Color': colour, 'Subsurface': weight,
                  'Subsurface Radius': radius, 'Subsurface IOR': ior, 'Subsurface Anisotropy': g}
    sss = F.subsurface_arrays('PRINCIPLED', inputs, method, version, n)
    st, al, gv, _ = F.coefficients(sss, version, unit_scale=0.5)
    for i in range(n):
        one = {k: (v[i] if isinstance(v, np.ndarray) else v) for k, v in inputs.items()}
        p = M.principled_subsurface(one, method, version)
        if p is None:
            assert (st[i] == M.SIGMA_T_OPAQUE).all() and (al[i] == 0.0).all()
            continue
        med, _ = M.medium_from_subsurface(p['albedo'], p['radius'], p['anisotropy'], p['ior'], p['method'], version,
                                          0.5)
        np.testing.assert_allclose(st[i], med['sigma_t'], rtol=1e-9, err_msg=f"point {i}")
        np.testing.assert_allclose(al[i], med['albedo'], rtol=1e-9, atol=1e-12, err_msg=f"point {i}")
        assert gv[i] == pytest.approx(med['anisotropy'])


def test_sss_node_arrays_match_scalar():
    n = 5
    colour = np.linspace(0.1, 0.9, 15).reshape(n, 3)
    inputs = {'Color': colour, 'Radius': (1.0, 0.5, 0.25), 'Scale': np.linspace(0.01, 0.1, n), 'IOR': 1.3,
              'Anisotropy': 0.2}
    st, al, _, _ = F.coefficients(F.subsurface_arrays('SSS', inputs, 'RANDOM_WALK', (3, 4), n), (3, 4))
    for i in range(n):
        p = M.sss_node_subsurface({k: (v[i] if isinstance(v, np.ndarray) else v) for k, v in inputs.items()},
                                  'RANDOM_WALK', (3, 4))
        med, _ = M.medium_from_subsurface(p['albedo'], p['radius'], p['anisotropy'], p['ior'], p['method'], (3, 4))
        np.testing.assert_allclose(st[i], med['sigma_t'], rtol=1e-9)
        np.testing.assert_allclose(al[i], med['albedo'], rtol=1e-9)


def test_textured_colour_is_baked_at_levels():
    """A textured Subsurface Color: the ratio is taken at the mean colour (1 when nothing else is
    textured), and the colour goes to LEVELS media evenly spaced between the 2 % and 98 % quantiles
    of the points' colours, each the conversion of that colour (Cycles' walk keeps the colour of its
    start). A uniform colour gives no levels."""
    n = 101
    colour = np.linspace(0.2, 0.8, n)[:, None] * np.array([1.0, 0.9, 0.8])
    inputs = {'Subsurface': 1.0, 'Subsurface Color': colour, 'Subsurface Radius': (0.1, 0.05, 0.02)}
    sss = F.subsurface_arrays('PRINCIPLED', inputs, 'RANDOM_WALK', (3, 4), n)
    host, _, ratio, levels = F.medium_and_ratio(sss, (3, 4), 1.0, 'CALIBRATED', 0.004)
    np.testing.assert_allclose(ratio, 1.0, rtol=1e-6)
    np.testing.assert_allclose(levels['values'], colour, rtol=1e-6)
    lo, hi = np.quantile(colour, (0.02, 0.98), axis=0)
    assert levels['levels'].shape == (F.LEVELS, 3)
    np.testing.assert_allclose(levels['levels'][0], lo)
    np.testing.assert_allclose(levels['levels'][-1], hi)
    step = np.tile((hi - lo) / (F.LEVELS - 1), (F.LEVELS - 1, 1))
    np.testing.assert_allclose(np.diff(levels['levels'], axis=0), step)
    for c, med in zip(levels['levels'], levels['media']):
        ref, _ = M.medium_from_subsurface(tuple(c), (0.1, 0.05, 0.02), 0.0, 1.4, sss['method'], (3, 4))
        np.testing.assert_allclose(med['sigma_t'], ref['sigma_t'], rtol=1e-9)
        np.testing.assert_allclose(med['albedo'], ref['albedo'], rtol=1e-9)
    flat = F.subsurface_arrays('PRINCIPLED', dict(inputs, **{'Subsurface Color': (0.5, 0.5, 0.5, 1.0)}),
                               'RANDOM_WALK', (3, 4), n)
    assert F.medium_and_ratio(flat, (3, 4), 1.0, 'CALIBRATED', 0.004)[3] is None


def test_ratio_follows_a_textured_radius():
    """A textured radius with one colour: no levels, and the ratio is each point's attenuation over
    the host's (the mean radius): a shorter radius attenuates faster; under the paper model the
    ratio of sigma_t alone."""
    n = 3
    radius = np.array([[0.05] * 3, [0.1] * 3, [0.15] * 3])
    inputs = {'Subsurface': 1.0, 'Subsurface Color': (0.7, 0.7, 0.7, 1.0), 'Subsurface Radius': radius}
    sss = F.subsurface_arrays('PRINCIPLED', inputs, 'RANDOM_WALK', (3, 4), n)
    host, _, ratio, levels = F.medium_and_ratio(sss, (3, 4), 1.0, 'CALIBRATED', 0.004)
    assert levels is None
    assert ratio[0, 0] > ratio[1, 0] > ratio[2, 0] > 0.0
    np.testing.assert_allclose(ratio[1], 1.0, rtol=1e-6)  # the mean radius is the host's
    _, _, paper, _ = F.medium_and_ratio(sss, (3, 4), 1.0, 'PAPER')
    st, _, _, _ = F.coefficients(sss, (3, 4))
    np.testing.assert_allclose(paper[:, 0], st[:, 0] / st[1, 0], rtol=1e-5)


def test_combine_levels_interpolates_ln_radiance_at_each_colour():
    levels = np.array([[0.2, 0.2, 0.2], [0.5, 0.5, 0.5], [0.8, 0.8, 0.8]])
    results = [np.full((4, 3), v, np.float32) for v in (1.0, 4.0, 2.0)]  # not monotonic in the colour
    results[1][3] = 0.0  # outside the medium in the middle level: stays 0
    colour = np.array([[0.2, 0.5, 0.8], [0.35, 0.65, 0.1], [0.9, 0.5, 0.5], [0.5, 0.5, 0.5]])
    out = F.combine_levels(results, colour, levels)
    np.testing.assert_allclose(out[0], (1.0, 4.0, 2.0), rtol=1e-6)        # at the levels: those bakes
    np.testing.assert_allclose(out[1], (2.0, math.sqrt(8.0), 1.0), rtol=1e-6)  # halfway in ln L; clamped below
    np.testing.assert_allclose(out[2], (2.0, 4.0, 4.0), rtol=1e-6)        # clamped above
    assert (out[3] == 0.0).all()
    vol = F.combine_levels([r.reshape(2, 2, 1, 3) for r in results], colour.reshape(2, 2, 1, 3), levels)
    np.testing.assert_allclose(vol.reshape(4, 3), out)
    grey = F.combine_levels([r[:, :1] for r in results], np.full((4, 3), 0.35), levels)  # one channel: luminance
    np.testing.assert_allclose(grey[:3, 0], 2.0, rtol=1e-6)


def test_textured_volume_density_is_an_exact_ratio():
    n = 4
    density = np.array([0.5, 1.0, 2.0, 4.5])
    inputs = {'Density': density, 'Color': (0.8, 0.6, 0.4, 1.0), 'Absorption Color': (0.1, 0.1, 0.1, 1.0),
              'Anisotropy': 0.2}
    host, _, ratio = F.volume_medium_and_ratio(inputs, n, 1.0, 'CALIBRATED', 0.004)
    np.testing.assert_allclose(ratio, np.repeat((density / density.mean())[:, None], 3, 1), rtol=1e-6)
    flat, _ = M.volume_medium({'kind': 'PRINCIPLED_VOLUME', 'name': '', 'inputs': dict(inputs, Density=2.0)})
    np.testing.assert_allclose(host['sigma_t'], flat['sigma_t'])
    st, al, _ = F.volume_arrays(inputs, n)
    np.testing.assert_allclose(al, np.broadcast_to(flat['albedo'], (n, 3)))
    np.testing.assert_allclose(st[1], np.asarray(flat['sigma_t']) / 2.0)
