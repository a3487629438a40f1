"""Numerical stability of lucent_native.bake at the extremes (issue 4): sigma from 1e-3 to 1e6 /m,
objects from 1 mm to 1 km, resolution from 4 up to the memory guard, light strength from 1e-6 to
1e9, a light inside the object and grazing light. Every result must be finite and >= 0 with no
crash; thicker and denser must be darker; scaling the scene by k and sigma by 1/k must give the
same radiance. Each case runs for both edge-cost models. Small grids keep the file fast."""

import math

import numpy as np
import pytest

from conftest import old_bake

MODELS = ("paper", "calibrated")


def box(size, centre=(0.0, 0.0, 0.0)):
    """A closed axis-aligned box: vertices (8, 3) float32 metres, triangles (12, 3) int32, outward."""
    sx, sy, sz = (np.asarray(size, np.float64) / 2.0)
    c = np.asarray(centre, np.float64)
    v = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)]) + c
    # vertex index = 4*ix + 2*iy + iz
    quads = [(0, 1, 3, 2), (4, 6, 7, 5),  # -x, +x
             (0, 4, 5, 1), (2, 3, 7, 6),  # -y, +y
             (0, 2, 6, 4), (1, 5, 7, 3)]  # -z, +z
    t = []
    for a, b, cc, d in quads:
        t += [(a, b, cc), (a, cc, d)]
    return v.astype(np.float32), np.array(t, np.int32)


def sun(direction=(0.0, 0.0, 1.0), strength=10.0):
    return {"type": "SUN", "direction": direction, "strength": strength, "color": (1.0, 1.0, 1.0)}


def medium(sigma, albedo=0.99):
    return {"sigma_t": (sigma, sigma, sigma), "albedo": (albedo, albedo, albedo), "anisotropy": 0.0, "ior": 1.4}


def exit_point(thickness):
    """The centre of the +z (exit) face of a slab centred at the origin."""
    return np.array([[0.0, 0.0, thickness / 2.0]], np.float32)


def bake_slab(ln, thickness, sigma, model, width=None, strength=10.0, resolution=24, points=None, **kw):
    width = width if width is not None else 4.0 * thickness
    v, t = box((width, width, thickness))
    pts = exit_point(thickness) if points is None else points
    r = old_bake(ln, v, t, [sun(strength=strength)], media=medium(sigma), points=pts, resolution=resolution,
                model=model, **kw)
    return np.asarray(r["radiance"], np.float64)


def assert_clean(x):
    x = np.asarray(x)
    assert np.all(np.isfinite(x)), f"non-finite radiance: {x[~np.isfinite(x)][:5]}"
    assert np.all(x >= 0), f"negative radiance: {x[x < 0][:5]}"


@pytest.mark.parametrize("model", MODELS)
def test_sigma_range_finite_and_monotonic(ln, model):
    T = 0.01
    sigmas = [1e-3, 1e-1, 1e1, 1e2, 1e3, 1e4, 1e6]
    L = [bake_slab(ln, T, s, model)[0, 0] for s in sigmas]
    assert_clean(L)
    # more sigma is darker (equal once both underflow to 0)
    for a, b, s in zip(L, L[1:], sigmas[1:]):
        assert b <= a, f"sigma {s}: {b} > {a}"
    assert L[0] > 0, "a nearly transparent slab must let light through"
    assert L[-1] < 1e-30 * max(L[0], 1e-30) or L[-1] == 0.0


@pytest.mark.parametrize("model", MODELS)
def test_thicker_is_darker(ln, model):
    width = 0.08
    L = [bake_slab(ln, T, 300.0, model, width=width, resolution=48)[0, 0] for T in (0.002, 0.004, 0.008, 0.016)]
    assert_clean(L)
    assert all(b < a for a, b in zip(L, L[1:])), f"not strictly darker with thickness: {L}"


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("size", [1e-3, 1.0, 1e3])
def test_object_size_range(ln, model, size):
    # Same optical thickness (sigma * T = 3) at every size: the radiance must not depend on size.
    L = bake_slab(ln, size, 3.0 / size, model)
    assert_clean(L)
    assert L[0, 0] > 0


@pytest.mark.parametrize("model", MODELS)
def test_scale_invariance(ln, model):
    # Scale the scene by k and sigma by 1/k: the grid is the same in voxels, every optical path and
    # every irradiance is unchanged, so the radiance must be too (float32 rounding only).
    T, sigma = 0.01, 200.0
    pts = np.array([[0.0, 0.0, T / 2], [0.01, 0.005, T / 2], [0.0, 0.02, 0.0], [-0.015, 0.0, -T / 2]], np.float32)
    ref = bake_slab(ln, T, sigma, model, width=0.05, points=pts)
    assert_clean(ref)
    assert np.all(ref > 0)
    for k in (1e-3, 7.0, 1e3):
        got = bake_slab(ln, T * k, sigma / k, model, width=0.05 * k, points=pts * np.float32(k))
        np.testing.assert_allclose(got, ref, rtol=2e-3, err_msg=f"k={k}")


@pytest.mark.parametrize("model", MODELS)
def test_light_strength_range_linear(ln, model):
    T = 0.01
    base = bake_slab(ln, T, 200.0, model, strength=1.0)[0, 0]
    assert base > 0
    for s in (1e-6, 1e-3, 1e3, 1e9):
        L = bake_slab(ln, T, 200.0, model, strength=s)
        assert_clean(L)
        # Radiance is linear in the light (Eq. 2 puts P inside the log, Eq. 1 takes it out).
        assert L[0, 0] == pytest.approx(base * s, rel=1e-4), f"strength {s}"


def test_resolution_range_and_memory_guard(ln):
    v, t = box((0.02, 0.02, 0.01))
    for res in (4, 5, 8, 64):
        r = old_bake(ln, v, t, [sun()], media=medium(100.0), resolution=res)
        assert_clean(r["radiance"])
    # A grid over the budget is refused before anything is allocated, as MemoryError.
    with pytest.raises(MemoryError):
        old_bake(ln, v, t, [sun()], media=medium(100.0), resolution=512, memory_budget=64 << 20)
    with pytest.raises(MemoryError):
        # default budget (4 GiB); 1024 is the largest resolution since issue 9 (was 2048)
        old_bake(ln, v, t, [sun()], media=medium(100.0), resolution=1024)
    with pytest.raises(ValueError):
        old_bake(ln, v, t, [sun()], media=medium(100.0), resolution=3)


@pytest.mark.parametrize("model", MODELS)
def test_light_inside_object(ln, model):
    v, t = box((0.04, 0.04, 0.04))
    pts = np.array([[0.0, 0.0, 0.02], [0.02, 0.0, 0.0], [0.0, 0.0, 0.0]], np.float32)
    for kind in ("POINT", "SPOT"):
        light = {"type": kind, "position": (0.0, 0.0, 0.0), "direction": (0.0, 0.0, 1.0), "strength": 5.0,
                 "color": (1.0, 1.0, 1.0), "spot_angle": 1.0}
        r = old_bake(ln, v, t, [light], media=medium(100.0), points=pts, resolution=24, model=model)
        assert_clean(r["radiance"])


@pytest.mark.parametrize("model", MODELS)
def test_grazing_light(ln, model):
    # The sun almost parallel to the lit face: texel irradiance ~ cos(89.99 deg); and exactly parallel
    # to two of the faces.
    v, t = box((0.04, 0.04, 0.01))
    pts = np.array([[0.0, 0.0, 0.005], [0.0, 0.0, -0.005], [0.02, 0.0, 0.0]], np.float32)
    for d in ((math.sin(math.radians(89.99)), 0.0, math.cos(math.radians(89.99))), (1.0, 0.0, 0.0),
              (0.0, 1.0, 1e-7)):
        r = old_bake(ln, v, t, [sun(direction=d)], media=medium(100.0), points=pts, resolution=24, model=model)
        assert_clean(r["radiance"])


def test_calibrated_darker_with_sigma_per_channel(ln):
    # Per-channel edge costs: the channel with the larger sigma_t (same albedo) must be darker.
    T = 0.006
    v, t = box((0.04, 0.04, T))
    m = {"sigma_t": (200.0, 400.0, 800.0), "albedo": (0.99, 0.99, 0.99), "anisotropy": 0.0, "ior": 1.4}
    r = np.asarray(old_bake(ln, v, t, [sun()], media=m, points=exit_point(T), resolution=24,
                            model="calibrated")["radiance"])
    assert_clean(r)
    assert r[0, 0] > r[0, 1] > r[0, 2] >= 0
