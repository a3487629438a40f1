"""bake through the module, on real meshes: shapes, finiteness, lit against shadowed side, the
result dict, and validation."""
import numpy as np
import pytest

from conftest import old_bake

TIME_KEYS = {"voxelize_ms", "medium_ms", "rsm_ms", "inject_ms", "solve_ms", "radiance_ms", "sample_ms", "total_ms"}


def _lit_vs_shadow(ln, v, t, resolution, sigma):
    d = np.array([0.0, -0.6, -0.8])  # light travels down and to -y: lights the +y, +z side
    sun = {"type": "SUN", "direction": list(d), "strength": 3.0}
    r = old_bake(ln, v, t, [sun], {"sigma_t": sigma}, resolution=resolution)
    L = r["radiance"]
    assert L.shape == (len(v), 3) and L.dtype == np.float32
    assert np.isfinite(L).all() and (L >= 0).all()
    assert set(r["times"]) == TIME_KEYS
    assert all(x >= 0 for x in r["times"].values())
    assert r["times"]["total_ms"] >= r["times"]["solve_ms"]
    # Vertices on the side facing the light against those on the far side.
    s = (v - v.mean(0)) @ (-d)
    lit, shadow = L[s > np.quantile(s, 0.8), 0], L[s < np.quantile(s, 0.2), 0]
    assert lit.mean() > 5 * shadow.mean()
    return r


def test_bunny(ln, mesh_dir, ply):
    v, t = ply(f"{mesh_dir}/bunny.ply")
    r = _lit_vs_shadow(ln, v, t, 48, sigma=30.0 / 9.9)
    assert r["grid"].shape[0] > 40


def test_dragon_5k(ln, mesh_dir, ply):
    v, t = ply(f"{mesh_dir}/dragon_5k.ply")
    _lit_vs_shadow(ln, v, t, 48, sigma=30.0 / 0.2)


def test_volume_channels_and_grey_shortcut(ln, mesh_dir, ply):
    v, t = ply(f"{mesh_dir}/bunny.ply")
    sun = {"type": "SUN", "direction": [0, 0, -1], "strength": 1.0}
    r3 = old_bake(ln, v, t, [sun], {"sigma_t": 2.0}, resolution=24, return_volume=True)
    g = r3["grid"]
    assert r3["volume"].shape == g.shape + (3,) and r3["paths"].shape == g.shape + (3,)
    medium = g.solid | g.surface
    assert np.isinf(r3["paths"][~medium]).all()                     # never entered
    assert (r3["volume"][~medium] == 0).all()
    r1 = old_bake(ln, v, t, [sun], {"sigma_t": 2.0}, resolution=24, channels=1)
    assert r1["radiance"].shape == (len(v), 1)
    np.testing.assert_allclose(r1["radiance"][:, 0], r3["radiance"][:, 0], rtol=1e-6)
    # A coloured medium: red (least extinction) is brightest on average.
    rc = old_bake(ln, v, t, [sun], {"sigma_t": [1.0, 3.0, 9.0]}, resolution=24)["radiance"]
    assert rc[:, 0].mean() > rc[:, 1].mean() > rc[:, 2].mean()
    # Two lights add power: at least as bright everywhere.
    back = {"type": "SUN", "direction": [0, 0, 1], "strength": 1.0}
    r2 = old_bake(ln, v, t, [sun, back], {"sigma_t": 2.0}, resolution=24)["radiance"]
    assert (r2 >= r3["radiance"] * (1 - 1e-6)).all()


def test_thread_count_does_not_change_results(ln, mesh_dir, ply):
    v, t = ply(f"{mesh_dir}/dragon_5k.ply")
    spot = {"type": "SPOT", "position": [0.0, 0.3, 0.0], "direction": [0, -1, 0], "spot_angle": 1.2,
            "spot_blend": 0.3, "strength": 2.0, "color": [1.0, 0.8, 0.6]}
    a = old_bake(ln, v, t, [spot], {"sigma_t": 100.0}, resolution=32, threads=1)["radiance"]
    b = old_bake(ln, v, t, [spot], {"sigma_t": 100.0}, resolution=32, threads=2)["radiance"]
    np.testing.assert_array_equal(a, b)
    assert a.max() > 0


def test_validation(ln, mesh_dir, ply):
    v, t = ply(f"{mesh_dir}/bunny.ply")
    sun = {"type": "SUN"}
    with pytest.raises(ValueError, match="model"):
        old_bake(ln, v, t, [sun], model="exact", resolution=16)
    with pytest.raises(ValueError, match="channels"):
        old_bake(ln, v, t, [sun], channels=2, resolution=16)
    with pytest.raises(ValueError, match="rsm_factor"):
        old_bake(ln, v, t, [sun], rsm_factor=0, resolution=16)
    with pytest.raises(ValueError, match="connectivity"):
        old_bake(ln, v, t, [sun], connectivity=7, resolution=16)
    with pytest.raises(ValueError, match="strength"):
        old_bake(ln, v, t, [{"type": "SUN", "strength": -1.0}], resolution=16)
    with pytest.raises(ValueError, match="sigma_t"):
        old_bake(ln, v, t, [sun], {"sigma_t": -1.0}, resolution=16)
    with pytest.raises(ValueError, match="point"):
        pts = np.zeros((2, 3), np.float32)
        pts[1, 0] = np.nan
        old_bake(ln, v, t, [sun], points=pts, resolution=16)
    with pytest.raises(ValueError):
        old_bake(ln, v, t, [sun], points=np.zeros((3, 2), np.float32), resolution=16)
    with pytest.raises(ValueError, match="density"):
        # (a negative density is clamped to 0 since issue 9, as the add-on did; Inf is refused)
        old_bake(ln, v, t, [sun], density=np.full((2, 2, 2), np.inf, np.float32), density_origin=[0, 0, 0],
                density_voxel_size=1.0, resolution=16)
    with pytest.raises(ln.Cancelled):
        old_bake(ln, v, t, [sun], resolution=16, progress=lambda f: True)


@pytest.mark.parametrize("light", [
    {"type": "POINT", "position": [0.0, 0.0, 0.0], "strength": 1e9},        # inside the object
    {"type": "SUN", "direction": [1.0, 0.0, -1e-4], "strength": 1e-6},      # grazing and faint
    {"type": "SPOT", "position": [0.0, 0.0, 30.0], "direction": [0, 0, -1], "spot_angle": 0.05,
     "spot_blend": 1.0, "strength": 10.0},                                   # narrow cone
    {"type": "AREA", "position": [0.0, 0.0, 30.0], "direction": [0, 0, -1], "area_u": [3, 0, 0],
     "area_v": [0, 2, 0], "area_samples": 2, "strength": 10.0},
])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_extreme_lights_and_scales_stay_finite(ln, mesh_dir, ply, light, scale):
    v, t = ply(f"{mesh_dir}/bunny.ply")
    v = (v - v.mean(0)) * np.float32(scale / 10.0)
    light = dict(light)
    if "position" in light:
        light["position"] = list(np.asarray(light["position"]) * scale / 10.0)
    for k in ("area_u", "area_v"):
        if k in light:
            light[k] = list(np.asarray(light[k]) * scale / 10.0)
    r = old_bake(ln, v, t, [light], {"sigma_t": 20.0 / scale}, resolution=20)
    L = r["radiance"]
    assert np.isfinite(L).all() and (L >= 0).all()
    assert L.max() > 0
