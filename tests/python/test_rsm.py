"""render_rsm through the module: flux bookkeeping, visibility, dtypes and validation."""
import numpy as np
import pytest


def box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]]
                  for i in range(8)], np.float32)
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    t = np.array([tri for q in quads for tri in ([q[0], q[1], q[2]], [q[0], q[2], q[3]])], np.int32)
    return v, t


def test_sun_on_cube_lights_one_face(ln):
    v, t = box([0, 0, 0], [1, 1, 1])
    h = 1 / 16
    d = ln.render_rsm(v, t, {"type": "SUN", "direction": [0, 0, -1], "strength": 2.0},
                      origin=[-h, -h, -h], voxel_size=h, dims=(18, 18, 18), factor=2)
    assert set(d) == {"position", "normal", "flux", "cos_theta", "triangle"}
    assert d["position"].dtype == np.float32 and d["position"].shape[1] == 3
    assert np.allclose(d["position"][:, 2], 1.0, atol=1e-6)          # only the top face
    assert np.allclose(d["normal"], [0, 0, 1], atol=1e-6)
    assert d["flux"][:, 0].sum() == pytest.approx(2.0, rel=1e-3)     # E * area
    assert set(np.unique(d["triangle"])) <= {2, 3}                   # the two top triangles


def test_point_light_total_power_on_bunny_is_bounded(ln, mesh_dir, ply):
    v, t = ply(f"{mesh_dir}/bunny.ply")
    g = ln.voxelize(v, t, resolution=32)
    c = v.mean(0)
    light = {"type": "POINT", "position": list(c + [0, 0, 30]), "strength": 5.0}
    d = ln.render_rsm(v, t, light, g.origin, g.voxel_size, g.shape, factor=2)
    total = d["flux"][:, 0].sum()
    # Less than what the bunny's bounding sphere could intercept, and clearly above zero.
    r = np.linalg.norm(v - c, axis=1).max()
    dist = 30.0
    cap = 5.0 * 2 * np.pi * (1 - np.sqrt(1 - (r / dist) ** 2))
    assert 0.2 * cap < total < cap
    # All lit points face the light.
    to_light = np.asarray(light["position"], np.float32) - d["position"]
    assert (np.einsum("ij,ij->i", d["normal"], to_light) > 0).all()


def test_rsm_validation(ln):
    v, t = box([0, 0, 0], [1, 1, 1])
    args = dict(origin=[0, 0, 0], voxel_size=0.1, dims=(10, 10, 10))
    with pytest.raises(ValueError, match="direction"):
        ln.render_rsm(v, t, {"type": "SUN", "direction": [0, 0, 0]}, **args)
    with pytest.raises(ValueError, match="spot_angle"):
        ln.render_rsm(v, t, {"type": "SPOT", "spot_angle": 0.0}, **args)
    with pytest.raises(ValueError, match="factor"):
        ln.render_rsm(v, t, {"type": "SUN"}, factor=0, **args)
    with pytest.raises(ValueError, match="unknown light"):
        ln.render_rsm(v, t, {"type": "LASER"}, **args)
