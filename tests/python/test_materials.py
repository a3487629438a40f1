"""addon/materials.py (and addon/units.py) in plain Python: the Cycles SSS conversion per Blender
version and method, imported without bpy."""

import importlib.util
import math
import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _load(name):
    spec = importlib.util.spec_from_file_location(f"lucent_{name}", os.path.join(ROOT, "addon", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


M = _load("materials")
U = _load("units")

# research/mission_anchors.md 4.4, computed by an independent re-implementation of Cycles' code:
# Base Color (0.8, 0.5, 0.4), Radius (1, 0.2, 0.1), Scale 0.05 m, g = 0, IOR 1.4.
BASE = (0.8, 0.5, 0.4, 1.0)
V4 = {'Base Color': BASE, 'Subsurface Weight': 1.0, 'Subsurface Scale': 0.05, 'Subsurface Radius': (1.0, 0.2, 0.1),
      'Subsurface IOR': 1.4, 'IOR': 1.4, 'Subsurface Anisotropy': 0.0}
V3 = {'Base Color': (0.1, 0.1, 0.1, 1.0), 'Subsurface': 0.05, 'Subsurface Color': BASE,
      'Subsurface Radius': (1.0, 0.2, 0.1), 'Subsurface IOR': 1.4, 'IOR': 1.45, 'Subsurface Anisotropy': 0.0}
REFERENCE = {  # (method identifier, version): (sigma_t 1/m, alpha)
    ('RANDOM_WALK', (4, 1)): ((251, 1257, 2513), (0.992, 0.914, 0.853)),
    ('BURLEY', (4, 1)): ((251, 1257, 2513), (0.992, 0.914, 0.853)),
    ('RANDOM_WALK_SKIN', (4, 1)): ((279, 387, 549), (0.992, 0.914, 0.853)),
    ('RANDOM_WALK', (5, 3)): ((20, 100, 200), (0.991, 0.912, 0.851)),
}


def close(a, b, rel):
    return all(abs(x - y) <= rel * abs(y) for x, y in zip(a, b))


@pytest.mark.parametrize("key", sorted(REFERENCE))
def test_principled_v4_matches_reference(key):
    method, version = key
    medium, notes = M.medium_from_node('PRINCIPLED', V4, method, version)
    st, al = REFERENCE[key]
    assert close(medium['sigma_t'], st, 0.002), medium
    assert close(medium['albedo'], al, 0.001), medium
    assert notes == []
    assert set(medium) == {'sigma_t', 'albedo', 'anisotropy', 'ior'}  # only keys the engine accepts


def test_version_changes_meaning_of_random_walk():
    # 'RANDOM_WALK' is the albedo-adjusted walk in 3.x and the fixed-radius walk in 4.0-5.1.
    assert M.canonical_method('RANDOM_WALK', (3, 4)) == M.RW_SKIN
    assert M.canonical_method('RANDOM_WALK', (4, 0)) == M.RW_FIXED
    assert M.canonical_method('RANDOM_WALK_FIXED_RADIUS', (3, 4)) == M.RW_FIXED
    assert M.canonical_method('RANDOM_WALK_SKIN', (4, 2)) == M.RW_SKIN
    assert M.canonical_method('RANDOM_WALK', (5, 2)) == M.RW_VDH_4PI
    assert M.canonical_method('RANDOM_WALK', (5, 3)) == M.RW_VDH
    with pytest.raises(M.MaterialError):
        M.canonical_method('RANDOM_WALK_SKIN', (3, 4))
    with pytest.raises(M.MaterialError):
        M.canonical_method('NOPE', (4, 0))


def test_principled_v3_mixes_colour_and_scales_radius_by_subsurface():
    # 3.x: radius = Subsurface Radius * Subsurface and albedo = mix(Base, Subsurface Color, Subsurface).
    # With Subsurface 0.05 the radius equals the 4.x Scale 0.05 case, but the albedo is mixed.
    p = M.principled_subsurface(V3, 'RANDOM_WALK', (3, 4))
    assert p['method'] == M.RW_SKIN
    assert close(p['radius'], (0.05, 0.01, 0.005), 1e-9)
    expect = tuple(0.1 + (c - 0.1) * 0.05 for c in BASE[:3])
    assert close(p['albedo'], expect, 1e-9)
    # Subsurface Color == Base Color: 3.x Random Walk equals 4.x Random Walk (Skin).
    v3 = dict(V3, **{'Base Color': BASE})
    m3, _ = M.medium_from_node('PRINCIPLED', v3, 'RANDOM_WALK', (3, 4))
    m4, _ = M.medium_from_node('PRINCIPLED', V4, 'RANDOM_WALK_SKIN', (4, 1))
    assert close(m3['sigma_t'], m4['sigma_t'], 1e-6) and close(m3['albedo'], m4['albedo'], 1e-9)
    # and 3.x Fixed Radius equals 4.x Random Walk.
    m3f, _ = M.medium_from_node('PRINCIPLED', v3, 'RANDOM_WALK_FIXED_RADIUS', (3, 4))
    m4f, _ = M.medium_from_node('PRINCIPLED', V4, 'RANDOM_WALK', (4, 1))
    assert close(m3f['sigma_t'], m4f['sigma_t'], 1e-6)


def test_ior_source_depends_on_version_and_method():
    v4 = dict(V4, **{'Subsurface IOR': 1.3, 'IOR': 1.6})
    assert M.principled_subsurface(v4, 'RANDOM_WALK_SKIN', (4, 1))['ior'] == 1.3
    assert M.principled_subsurface(v4, 'RANDOM_WALK', (4, 1))['ior'] == 1.6
    v3 = dict(V3, **{'Subsurface IOR': 1.3, 'IOR': 1.6})
    assert M.principled_subsurface(v3, 'BURLEY', (3, 4))['ior'] == 1.3  # 3.x passes Subsurface IOR
    # Skin's radius depends on IOR through F_dr; fixed-radius modes do not.
    a = M.medium_from_node('PRINCIPLED', dict(V4, **{'Subsurface IOR': 1.2}), 'RANDOM_WALK_SKIN', (4, 1))[0]
    b = M.medium_from_node('PRINCIPLED', dict(V4, **{'Subsurface IOR': 2.0}), 'RANDOM_WALK_SKIN', (4, 1))[0]
    assert a['sigma_t'] != b['sigma_t']


def test_no_subsurface_is_opaque_and_said_so():
    m, notes = M.medium_from_node('PRINCIPLED', dict(V4, **{'Subsurface Weight': 0.0}), 'RANDOM_WALK', (4, 1))
    assert m['sigma_t'] == (M.SIGMA_T_OPAQUE,) * 3 and notes
    m, notes = M.medium_from_node('PRINCIPLED', dict(V3, **{'Subsurface': 0.0}), 'RANDOM_WALK', (3, 4))
    assert m['sigma_t'] == (M.SIGMA_T_OPAQUE,) * 3 and notes
    # one channel with zero radius: that channel only is opaque.
    inputs = dict(V4, **{'Subsurface Radius': (1.0, 0.0, 0.1)})
    m, notes = M.medium_from_node('PRINCIPLED', inputs, 'RANDOM_WALK', (4, 1))
    assert m['sigma_t'][1] == M.SIGMA_T_OPAQUE and m['sigma_t'][0] < 1e3 and len(notes) == 1


def test_sss_node_uses_radius_times_scale():
    inputs = {'Color': BASE, 'Scale': 0.05, 'Radius': (1.0, 0.2, 0.1), 'IOR': 1.4, 'Anisotropy': 0.0}
    m, _ = M.medium_from_node('SSS', inputs, 'RANDOM_WALK', (4, 1))
    assert close(m['sigma_t'], REFERENCE[('RANDOM_WALK', (4, 1))][0], 0.002)
    m3, _ = M.medium_from_node('SSS', inputs, 'RANDOM_WALK_FIXED_RADIUS', (3, 4))
    assert close(m3['sigma_t'], m['sigma_t'], 1e-9)


def test_unit_scale_converts_to_metres():
    # A scene in centimetres (scale_length 0.01): radius 0.05 units = 0.5 mm, so sigma_t is 100x.
    m1, _ = M.medium_from_node('PRINCIPLED', V4, 'RANDOM_WALK', (4, 1), unit_scale=1.0)
    m2, _ = M.medium_from_node('PRINCIPLED', V4, 'RANDOM_WALK', (4, 1), unit_scale=0.01)
    assert close(m2['sigma_t'], tuple(100 * s for s in m1['sigma_t']), 1e-9)
    with pytest.raises(M.MaterialError):
        M.medium_from_node('PRINCIPLED', V4, 'RANDOM_WALK', (4, 1), unit_scale=0.0)


def test_anisotropy_is_clamped_like_cycles_and_reduces_sigma():
    m0, _ = M.medium_from_node('PRINCIPLED', V4, 'RANDOM_WALK', (4, 1))
    mg, _ = M.medium_from_node('PRINCIPLED', dict(V4, **{'Subsurface Anisotropy': 0.5}), 'RANDOM_WALK', (4, 1))
    assert mg['anisotropy'] == 0.5
    # sigma_t = 1 / (d (1 - g)): the reduced extinction stays 1/d.
    assert close(tuple(s * 0.5 for s in mg['sigma_t']), m0['sigma_t'], 1e-9)
    mneg, _ = M.medium_from_node('PRINCIPLED', dict(V4, **{'Subsurface Anisotropy': -0.5}), 'RANDOM_WALK', (4, 1))
    assert mneg['anisotropy'] == 0.0  # clamped to [0, 0.9] before 5.2
    mneg52, _ = M.medium_from_node('PRINCIPLED', dict(V4, **{'Subsurface Anisotropy': -0.5}), 'RANDOM_WALK', (5, 2))
    assert mneg52['anisotropy'] == -0.5


def test_albedo_inversions_are_monotonic_and_bounded():
    for g in (0.0, 0.3, 0.8):
        prev = -1.0
        for i in range(1, 101):
            a = M.ckb_single_scattering_albedo(i / 100.0, g)
            assert 0.0 <= a <= M.ALPHA_MAX and a >= prev
            prev = a
    # van de Hulst's relation, round trip: a medium of single-scattering albedo alpha and g = 0
    # has multiple-scattering albedo A with s = sqrt((1 - alpha)/(1 - g alpha)) ... we check the
    # known end points instead: A = 1 -> alpha ~ 1, A -> 0 -> alpha -> 0.
    assert M.van_de_hulst_single_scattering_albedo(1.0, 0.0) > 0.999
    assert M.van_de_hulst_single_scattering_albedo(1e-4, 0.0) < 0.01


def test_dipole_inversion_matches_forward_model():
    f = M.fresnel_diffuse_reflectance(1.4)
    fa = (4.0 / 3.0) * (1 + f) / (1 - f)
    for A in (0.05, 0.3, 0.6, 0.9):
        ap = M.dipole_alpha_prime(A, fa)
        # 12 bisection steps (as Cycles): the root lies within 2^-12 of the answer; Rd is increasing.
        h = 2.0 ** -12
        assert M.dipole_rd(max(ap - h, 0.0), fa) <= A <= M.dipole_rd(min(ap + h, 1.0), fa)
    assert M.dipole_alpha_prime(0.0, fa) == 0.0 and M.dipole_alpha_prime(0.999, fa) == 0.999999
    # F_dr(1) is about 0 (no interface): the Egan-Hilgeman fit gives -0.0264.
    assert abs(M.fresnel_diffuse_reflectance(1.0)) < 0.03


# ---------------------------------------------------------------------------------------------
# units.py

IDENTITY = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 2], [0, 0, 0, 1]]


def test_light_conversion_constants():
    d, _ = U.light_to_engine('POINT', 100.0, (1, 1, 1), IDENTITY)
    assert math.isclose(d['strength'], 100.0 / (4 * math.pi))
    assert d['position'] == (0.0, 0.0, 2.0) and d['direction'] == (0.0, 0.0, -1.0)
    d, _ = U.light_to_engine('SUN', 5.0, (1, 1, 1), IDENTITY)
    assert d['strength'] == 5.0
    d, _ = U.light_to_engine('AREA', 100.0, (1, 1, 1), IDENTITY, area_shape='RECTANGLE', area_size=2.0, area_size_y=1.0)
    assert d['strength'] == 25.0 and d['area_u'] == (1.0, 0.0, 0.0) and d['area_v'] == (0.0, 0.5, 0.0)
    d, notes = U.light_to_engine('AREA', 100.0, (1, 1, 1), IDENTITY, area_shape='DISK', area_size=2.0)
    # equal area: (2 hu)(2 hv) = pi r^2 with r = 1
    assert math.isclose(4 * d['area_u'][0] * d['area_v'][1], math.pi) and notes
    d, _ = U.light_to_engine('SPOT', 100.0, (1, 1, 1), IDENTITY, spot_size=math.radians(45), spot_blend=0.25)
    assert math.isclose(d['spot_angle'], math.radians(45)) and d['spot_blend'] == 0.25
    with pytest.raises(U.LightError):
        U.light_to_engine('HEMI', 1.0, (1, 1, 1), IDENTITY)


def test_unit_scale_keeps_irradiance():
    # Cycles renders in scene units; the engine in metres. Scaling positions by s and intensities by
    # s^2 must leave the irradiance on a surface unchanged.
    for t in ('POINT', 'SPOT', 'AREA'):
        a, _ = U.light_to_engine(t, 100.0, (1, 1, 1), IDENTITY, unit_scale=1.0, spot_size=2.0)
        b, _ = U.light_to_engine(t, 100.0, (1, 1, 1), IDENTITY, unit_scale=0.01, spot_size=2.0)
        ea = U.irradiance(a, (0.3, 0.1, 0.0), (0, 0, 1))[0]
        eb = U.irradiance(b, (0.003, 0.001, 0.0), (0, 0, 1))[0]
        assert math.isclose(ea, eb, rel_tol=1e-9), t


def test_mirrored_transform_keeps_direction():
    m = [[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1], [0, 0, 0, 1]]
    d, _ = U.light_to_engine('SUN', 1.0, (1, 1, 1), m)
    assert d['direction'] == (0.0, 0.0, -1.0)


# ---------------------------------------------------------------------------------------------
# Which part of a material scatters (issue 12): materials.scattering_part on plain descriptions.

def _principled(name='Principled BSDF', scatters=True, weight=1.0):
    return {'kind': 'PRINCIPLED', 'name': name, 'type': 'Principled BSDF', 'scatters': scatters, 'weight': weight}


def _opaque(name, type_):
    return {'kind': 'OPAQUE', 'name': name, 'type': type_}


def test_opaque_materials_have_no_scattering_part():
    for desc, words in ((_opaque('Diffuse', 'Diffuse BSDF'), "Diffuse BSDF 'Diffuse'"),
                        (_opaque('Emission', 'Emission'), "Emission 'Emission'"),
                        (_principled(scatters=False), "subsurface: weight or radius 0"),
                        (None, "no shader is linked")):
        leaf, weight, notes = M.scattering_part(desc)
        assert leaf is None and weight == 0.0
        assert len(notes) == 1 and words in notes[0] and notes[0].startswith("nothing scatters inside"), notes


def test_mix_bakes_the_scattering_part_at_its_factor():
    sss = _principled('skin')
    # Cycles: the first input gets 1 - Fac, the second Fac.
    for fac, order, expected in ((0.3, 'second', 0.3), (0.3, 'first', 0.7), (1.0, 'first', 0.0)):
        inputs = [_opaque('dif', 'Diffuse BSDF'), sss] if order == 'second' else [sss, _opaque('dif', 'Diffuse BSDF')]
        leaf, weight, notes = M.scattering_part({'kind': 'MIX', 'name': 'Mix', 'fac': fac, 'inputs': inputs})
        if expected == 0.0:
            assert leaf is None
            continue
        assert leaf is sss and weight == pytest.approx(expected)
        assert any('weight' in n and f"{expected:.3g}" in n for n in notes), notes
    # Nested mixes multiply; Add keeps full weight; the node's own weight (metallic) multiplies too.
    inner = {'kind': 'MIX', 'name': 'inner', 'fac': 0.5,
             'inputs': [_opaque('e', 'Emission'), _principled('p', weight=0.8)]}
    outer = {'kind': 'MIX', 'name': 'outer', 'fac': 0.25, 'inputs': [inner, _opaque('g', 'Glossy BSDF')]}
    assert M.scattering_part(outer)[1] == pytest.approx(0.75 * 0.5 * 0.8)
    add = {'kind': 'ADD', 'name': 'add', 'inputs': [_opaque('e', 'Emission'), _principled('p')]}
    leaf, weight, notes = M.scattering_part(add)
    assert leaf['name'] == 'p' and weight == 1.0 and notes == []


def test_two_subsurface_shaders_bake_the_heavier_one():
    a, b = _principled('a'), {'kind': 'SSS', 'name': 'b', 'type': 'Subsurface Scattering', 'scatters': True}
    leaf, weight, notes = M.scattering_part({'kind': 'MIX', 'name': 'm', 'fac': 0.6, 'inputs': [a, b]})
    assert leaf is b and weight == pytest.approx(0.6)
    assert any("only 'b'" in n for n in notes)


def test_principled_weight_follows_metallic_and_transmission():
    assert M.principled_weight({'Subsurface': 0.3}, (3, 4)) == 1.0  # 3.x: Subsurface scales the radius only
    assert M.principled_weight({'Metallic': 0.5, 'Transmission': 0.5}, (3, 4)) == pytest.approx(0.25)
    assert M.principled_weight({'Subsurface Weight': 0.4, 'Metallic': 0.5}, (4, 2)) == pytest.approx(0.2)
    assert M.principled_weight({'Metallic': 2.0}, (3, 4)) == 0.0  # clamped to [0, 1]


# ---------------------------------------------------------------------------------------------
# Volume shaders as media (Cycles' svm volume closures).

def _vol(kind, name, **inputs):
    return {'kind': kind, 'name': name, 'type': kind, 'inputs': inputs}


def test_principled_volume_coefficients():
    # Density 2, Color (0.8, 0.5, 0.2), Absorption Color 0.25 (sqrt: 0.5), per Blender unit.
    d = _vol('PRINCIPLED_VOLUME', 'pv', Density=2.0, Color=(0.8, 0.5, 0.2, 1.0), **{'Absorption Color': (0.25,) * 3},
             Anisotropy=0.3)
    med, notes = M.volume_medium(d, unit_scale=0.5)
    ss = [2 * c for c in (0.8, 0.5, 0.2)]
    sa = [2 * (1 - c) * 0.5 for c in (0.8, 0.5, 0.2)]
    for c in range(3):
        assert med['sigma_t'][c] == pytest.approx((ss[c] + sa[c]) / 0.5)  # 1/m: per unit / (m per unit)
        assert med['albedo'][c] == pytest.approx(ss[c] / (ss[c] + sa[c]))
    assert med['anisotropy'] == pytest.approx(0.3) and med['ior'] == 1.0 and notes == []
    assert med['diffuse_entry'] is False  # unrefracted entry: the diffusion sources at one mean free path
    sub, _ = M.medium_from_subsurface((0.8,) * 3, (1.0,) * 3, 0.0, 1.4, M.RW_SKIN, (3, 4, 1))
    assert 'diffuse_entry' not in sub  # the engine's default, True: Cycles' walk enters through a cosine lobe


def test_scatter_plus_absorption_and_mixes():
    scatter = _vol('SCATTER', 's', Density=4.0, Color=(1.0, 0.5, 0.0, 1.0), Anisotropy=0.5)
    absorb = _vol('ABSORPTION', 'a', Density=1.0, Color=(0.2, 0.2, 0.2, 1.0))
    med, _ = M.volume_medium({'kind': 'ADD', 'name': 'add', 'inputs': [scatter, absorb]})
    np.testing.assert_allclose(med['sigma_t'], (4.8, 2.8, 0.8))
    np.testing.assert_allclose(med['albedo'], (4 / 4.8, 2 / 2.8, 0.0))
    assert med['anisotropy'] == pytest.approx(0.5)
    # A Mix halves each closure's density; g is the scattering-weighted mean of the lobes.
    s2 = _vol('SCATTER', 's2', Density=4.0, Color=(1.0, 1.0, 1.0, 1.0), Anisotropy=-0.5)
    mixed, _ = M.volume_medium({'kind': 'MIX', 'name': 'm', 'fac': 0.5, 'inputs': [scatter, s2]})
    np.testing.assert_allclose(mixed['sigma_t'], (4.0, 3.0, 2.0))
    assert mixed['anisotropy'] == pytest.approx((0.5 * 1.5 * 2 - 0.5 * 3 * 2) / (1.5 * 2 + 3 * 2))
    none, notes = M.volume_medium(_vol('PRINCIPLED_VOLUME', 'pv', Density=0.0))
    assert none is None and "no density" in notes[-1]


def test_volume_boundary():
    glass = {'kind': 'OPAQUE', 'name': 'g', 'type': 'Glass BSDF', 'transmits': True, 'ior': 1.33}
    clear = {'kind': 'OPAQUE', 'name': 't', 'type': 'Transparent BSDF', 'transmits': True, 'ior': 1.0}
    assert M.volume_boundary(None) == 1.0
    assert M.volume_boundary(glass) == 1.33
    assert M.volume_boundary({'kind': 'MIX', 'name': 'm', 'fac': 0.8, 'inputs': [clear, glass]}) == 1.33
    assert M.volume_boundary({'kind': 'MIX', 'name': 'm', 'fac': 0.5,
                              'inputs': [glass, _opaque('d', 'Diffuse BSDF')]}) is None
    assert M.volume_boundary(_principled(scatters=False)) is None  # a Principled that does not transmit
