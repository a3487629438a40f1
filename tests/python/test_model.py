"""The calibrated model through the Python module (native/include/lucent/model.h, docs/model.md):
the bindings agree with the documented formulas, a calibrated bake of a back-lit slab follows the
fitted law, and the model works with one channel and with several media."""

import math

import numpy as np
import pytest

from conftest import old_bake

from test_extremes import box, exit_point, sun

ETA = 1.4


def ft_normal(eta):
    return 1.0 - ((eta - 1.0) / (eta + 1.0)) ** 2


def ft_diffuse(eta):
    return 1.0 - (-1.440 / eta ** 2 + 0.710 / eta + 0.668 + 0.0636 * eta)


# Issue 4's slab material through the add-on's Cycles 3.4 Random Walk conversion: Radius
# (0.02, 0.01, 0.005) m, Subsurface Color 0.9 -> sigma_t = 36.95 / r, alpha = 0.99923.
SLAB = {"sigma_t": (1847.52, 3695.04, 7390.08), "albedo": (0.9992274,) * 3, "anisotropy": 0.0, "ior": ETA}


def formula(m, c, p):
    x = math.sqrt(3 * max(1 - m["albedo"][c] + p["absorption_floor"], 1e-12) * (1 - m["anisotropy"] * m["albedo"][c]))
    return p["scale"] * m["sigma_t"][c] * x, p["norm_scale"] * x ** p["norm_power"]


def test_bindings_match_the_documented_formulas(ln):
    p = ln.calibrated_params()
    m = dict(SLAB, anisotropy=0.4, albedo=(0.5, 0.9, 0.999))
    s = ln.calibrated_edge_sigma(m)
    n = ln.calibrated_normalization(m)
    for c in range(3):
        fs, fn = formula(m, c, p)
        assert s[c] == pytest.approx(fs, rel=1e-5)  # the medium is stored in float32
        assert n[c] == pytest.approx(fn, rel=1e-5)
    # The slab: Cycles decays at 4-6/r (docs/model.md); sigma_t would be 36.95/r.
    s = ln.calibrated_edge_sigma(SLAB)
    for c, r in enumerate((0.02, 0.01, 0.005)):
        assert 4.0 < s[c] * r < 6.5


def test_calibrated_slab_follows_the_fitted_law(ln):
    E = 10.0
    s = ln.calibrated_edge_sigma(SLAB)
    n = ln.calibrated_normalization(SLAB)
    for T in (0.004, 0.008):
        v, t = box((0.04, 0.04, T))
        r = np.asarray(old_bake(ln, v, t, [sun(strength=E)], media=SLAB, points=exit_point(T), voxel_size=0.0005,
                               model="calibrated")["radiance"])[0]
        for c in range(3):
            want = n[c] * ft_diffuse(ETA) * ft_normal(ETA) * E * math.exp(-s[c] * T)
            assert r[c] == pytest.approx(want, rel=0.2), f"T={T} channel {c}"


def test_calibrated_one_channel_and_several_media(ln):
    T = 0.006
    v, t = box((0.04, 0.04, T))
    r3 = np.asarray(old_bake(ln, v, t, [sun()], media=SLAB, points=exit_point(T), resolution=32,
                             model="calibrated")["radiance"])
    r1 = np.asarray(old_bake(ln, v, t, [sun()], media=SLAB, points=exit_point(T), resolution=32, model="calibrated",
                            channels=1)["radiance"])
    assert r1.shape == (1, 1) and np.isfinite(r1).all() and r1[0, 0] > 0
    # Luminance solve: between the darkest and the brightest channel.
    assert r3[0].min() <= r1[0, 0] <= r3[0].max()
    # Two media by triangle: the one with the larger radius (smaller sigma) transmits more.
    thin = dict(SLAB, sigma_t=tuple(x / 4 for x in SLAB["sigma_t"]))
    tm = np.zeros(len(t), np.int32)
    left = old_bake(ln, v, t, [sun()], media=[SLAB, thin], triangle_media=tm, points=exit_point(T), resolution=32,
                   model="calibrated")["radiance"]
    right = old_bake(ln, v, t, [sun()], media=[SLAB, thin], triangle_media=tm + 1, points=exit_point(T), resolution=32,
                    model="calibrated")["radiance"]
    assert np.all(np.asarray(right) > np.asarray(left))


def test_auto_resolution_and_display_cutoff(ln):
    s = min(ln.calibrated_edge_sigma(SLAB))
    assert ln.auto_resolution(0.05, [SLAB], 0.0, 2.0) == min(256, max(16, math.ceil(0.05 * 2.0 * s)))
    assert ln.auto_resolution(0.05, [SLAB], 0.0, 4.0) >= ln.auto_resolution(0.05, [SLAB], 0.0, 2.0)
    v, t = box((0.08, 0.08, 0.002))
    chord = ln.mean_chord_length(v, t)
    assert chord == pytest.approx(4 * 0.08 ** 2 * 0.002 / (2 * 0.08 ** 2 + 4 * 0.08 * 0.002), rel=1e-5)
    assert ln.auto_resolution(0.08, [SLAB], chord) == min(256, math.ceil(0.08 * 6.0 / chord))
    E = 10.0
    n_min = -math.log(ft_normal(ETA) * E)
    assert math.exp(-(ln.display_cutoff(E, ETA, 8) - n_min)) == pytest.approx(0.5 / 255)
    # A cutoff from display precision changes no value by more than half an 8-bit step of the
    # brightest seed radiance (Ft(1) E Ft_d for the paper model).
    T = 0.004
    v, t = box((0.03, 0.03, T))
    m = {"sigma_t": 400.0, "albedo": 0.0, "ior": ETA}
    pts = np.array([[0.0, 0.0, T / 2], [0.0, 0.0, -T / 2], [0.015, 0.0, 0.0]], np.float32)
    full = np.asarray(old_bake(ln, v, t, [sun(strength=E)], media=m, points=pts, resolution=48)["radiance"])
    cut = np.asarray(old_bake(ln, v, t, [sun(strength=E)], media=m, points=pts, resolution=48,
                             cutoff=ln.display_cutoff(E, ETA, 8))["radiance"])
    brightest = ft_diffuse(ETA) * ft_normal(ETA) * E
    assert np.abs(full - cut).max() <= 0.5 / 255 * brightest * 1.0001
