"""addon/material_field.py without Blender: the vectorized BSSRDF conversion equals the scalar one
of materials.py point by point, and the density ratio follows a textured input (issue 12)."""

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


def test_ratio_follows_a_textured_colour():
    """With a fixed radius (sigma_t does not depend on the colour) a darker Subsurface Color
    absorbs more: its points attenuate faster than the host (the mean colour). A uniform texture
    gives ratio 1 and the untextured medium."""
    n = 3
    colour = np.array([[0.2, 0.2, 0.2], [0.5, 0.5, 0.5], [0.8, 0.8, 0.8]])
    inputs = {'Subsurface': 1.0, 'Subsurface Color': colour, 'Subsurface Radius': (0.1, 0.1, 0.1)}
    fixed = F.subsurface_arrays('PRINCIPLED', inputs, 'RANDOM_WALK_FIXED_RADIUS', (3, 4), n)
    _, _, ratio = F.medium_and_ratio(fixed, (3, 4), 1.0, 'CALIBRATED', 0.004)
    assert ratio[0, 0] > ratio[1, 0] > ratio[2, 0] > 0.0
    # 3.4's Random Walk adjusts the radius to the colour (d = r sqrt(3 (1 - alpha'))), so the
    # attenuation changes less, and the other way: still not flat.
    sss = F.subsurface_arrays('PRINCIPLED', inputs, 'RANDOM_WALK', (3, 4), n)
    host, _, ratio = F.medium_and_ratio(sss, (3, 4), 1.0, 'CALIBRATED', 0.004)
    assert abs(ratio[0, 0] - 1.0) > 0.1 and abs(ratio[2, 0] - 1.0) > 0.05, ratio
    assert np.allclose(ratio[1], 1.0, atol=1e-6)  # the mean colour is the host
    flat = F.subsurface_arrays('PRINCIPLED', dict(inputs, **{'Subsurface Color': (0.5, 0.5, 0.5, 1.0)}),
                               'RANDOM_WALK', (3, 4), n)
    host2, _, ratio2 = F.medium_and_ratio(flat, (3, 4), 1.0, 'CALIBRATED', 0.004)
    np.testing.assert_allclose(ratio2, 1.0, rtol=1e-6)
    np.testing.assert_allclose(host2['sigma_t'], host['sigma_t'], rtol=1e-9)
    # Under the paper model the ratio is that of sigma_t alone.
    _, _, paper = F.medium_and_ratio(sss, (3, 4), 1.0, 'PAPER')
    st, _, _, _ = F.coefficients(sss, (3, 4))
    np.testing.assert_allclose(paper[:, 0], st[:, 0] / st[1, 0], rtol=1e-5)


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
