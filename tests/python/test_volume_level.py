"""Volume media under the diffusion model (issue 12; docs/model.md, "Volume media"): the transport
eigenvalue of addon/materials.py against tabulated values, and the bake of a back-lit slab whose
medium went through materials.diffusion_volume_medium decaying at the transport rate, where the
Principled Volume's own albedo decays at diffusion's faster one."""

import importlib.util
import math
import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_spec = importlib.util.spec_from_file_location('lucent_materials', os.path.join(ROOT, 'addon', 'materials.py'))
M = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(M)


@pytest.mark.parametrize('albedo, nu0', [(0.5, 1.04437), (0.9, 1.90320), (0.99, 5.7967)])
def test_transport_decay_is_the_case_eigenvalue(albedo, nu0):
    # nu0: the discrete eigenvalue of one-speed isotropic transport (Case and Zweifel 1967, Table 2), kappa = 1/nu0.
    k = M.transport_decay(albedo)
    assert k == pytest.approx(1.0 / nu0, rel=2e-4)
    assert albedo * math.log((1 + k) / (1 - k)) / (2 * k) == pytest.approx(1.0, abs=1e-9)


def test_transport_decay_limits_and_similarity():
    assert M.transport_decay(1.0) == 0.0 and M.transport_decay(0.0) == 1.0
    # Weak absorption: the diffusion limit sqrt(3 (1 - albedo)).
    assert M.transport_decay(0.9999) == pytest.approx(math.sqrt(3e-4), rel=1e-3)
    # Anisotropic: the isotropic rate of the similar medium, in units of sigma_t (1 - albedo g).
    a, g = 0.9, 0.6
    sim = a * (1 - g) / (1 - a * g)
    assert M.transport_decay(a, g) == pytest.approx(M.transport_decay(sim) * (1 - a * g), rel=1e-9)
    ks = [M.transport_decay(x) for x in np.linspace(0.2, 1.0, 17)]  # below ~0.1 it is 1 to double precision
    assert all(x > y for x, y in zip(ks, ks[1:]))


@pytest.mark.parametrize('g', [0.0, 0.5, -0.3])
@pytest.mark.parametrize('albedo', [0.5, 0.85, 0.95])
def test_effective_albedo_gives_the_bake_the_transport_decay(albedo, g):
    b = 0.0044555
    u = M.diffusion_volume_albedo(albedo, g, b)
    assert 0.0 <= u <= 1.0
    # diffusion_media.h: sigma_a = sigma_t (1 - u + b), sigma_s' = sigma_t u (1 - g); decay sqrt(3 sigma_a sigma_t').
    assert math.sqrt(3 * (1 - u + b) * (1 + b - g * u)) == pytest.approx(M.transport_decay(albedo, g), rel=1e-9)
    m = M.diffusion_volume_medium({'sigma_t': (50.0,) * 3, 'albedo': (albedo,) * 3, 'anisotropy': g, 'ior': 1.0}, b)
    assert m['albedo'] == (u,) * 3 and m['sigma_t'] == (50.0,) * 3 and m['anisotropy'] == g


def test_floor_dominated_albedo_stays_one():
    # Albedo so close to 1 that the walk-cap floor alone decays faster than transport: u = 1.
    assert M.diffusion_volume_albedo(0.9999, 0.0, 0.0044555) == 1.0
    assert M.diffusion_volume_albedo(0.9999, 0.0, 0.0) < 1.0


def _slab_exit(ln, medium, thickness):
    """Radiance at the centre of the unlit face of a 60 x 60 mm slab lit from behind by a sun, under
    the diffusion model at 1 mm voxels (thicknesses in whole voxels: both faces sit alike in the grid)."""
    w = 0.06
    v = np.array([[x, y, z] for z in (0.0, thickness) for y in (0.0, w) for x in (0.0, w)], np.float32)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    sun = ln.Light(type='SUN', direction=[0, 0, 1], strength=10.0)  # enters at z = 0
    params = ln.BakeParams(model='diffusion', voxel_size=0.001, channels=1, threads=1)
    # A volume's boundary: the sources at one mean free path (Medium.diffuse_entry False, as volume_medium sets it).
    med = ln.Medium(sigma_t=medium['sigma_t'][0], albedo=medium['albedo'][0], anisotropy=medium['anisotropy'], ior=1.0,
                    diffuse_entry=False)
    r = ln.bake(v, f, [sun], [med], params, points=np.array([[w / 2, w / 2, thickness]], np.float32))
    return float(r['radiance'][0, 0])


def test_bake_of_a_volume_medium_decays_at_the_transport_rate(ln):
    b = ln.calibrated_params()['absorption_floor']
    raw = {'sigma_t': (400.0,) * 3, 'albedo': (0.85,) * 3, 'anisotropy': 0.0, 'ior': 1.0}
    rates = {}
    for name, medium in (('raw', raw), ('effective', M.diffusion_volume_medium(raw, b))):
        rates[name] = math.log(_slab_exit(ln, medium, 0.012) / _slab_exit(ln, medium, 0.018)) / 0.006 / 400.0
    kappa = M.transport_decay(0.85)
    print(f"decay / sigma_t: transport {kappa:.4f}, bake of the effective medium {rates['effective']:.4f}, "
          f"of the Principled Volume's albedo {rates['raw']:.4f}")
    # Measured: 0.6425 (+2.1 %: 1 mm voxels, 0.25 of a decay length each) and 0.6847 (diffusion's 0.6807 + 0.6 %).
    assert rates['effective'] == pytest.approx(kappa, rel=0.03)
    assert rates['raw'] > 1.06 * kappa  # diffusion's own rate (with the floor): 0.681 against 0.630
