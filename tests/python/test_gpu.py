"""The GLSL backend (backend='gpu', llvmpipe in CI) against the CPU backend through the module:
distances, radiance volumes and sampled values on the bunny, a dragon and random grids; run-to-run
determinism; the fallback message. Tolerances are those of docs/gpu.md."""

import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, _native_dir, bake_kw, read_ply

GPU_OFF = os.environ.get("LUCENT_GPU") in ("off", "0")
pytestmark = pytest.mark.skipif(GPU_OFF, reason="LUCENT_GPU=off")


def rel_max(a, b, floor=1e-3):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    fin = np.isfinite(b)
    assert np.array_equal(fin, np.isfinite(a)), "reachability differs"
    if not fin.any():
        return 0.0
    return float((np.abs(a[fin] - b[fin]) / np.maximum(np.abs(b[fin]), floor)).max())


def test_gpu_info_names_a_gl43_context(ln):
    info = ln.gpu_info()
    assert "4." in info, info


@pytest.mark.parametrize("conn", [6, 18, 26])
def test_paths_match_cpu_with_mask_channels_and_cutoff(ln, conn):
    rng = np.random.default_rng(conn)
    shape = (21, 26, 17, 2)
    sigma = rng.uniform(0.1, 4.0, shape).astype(np.float32)
    mask = rng.random(shape[:3]) < 0.85
    seeds = np.full(shape, np.inf, np.float32)
    pick = rng.random(shape) < 0.01
    seeds[pick] = rng.uniform(0, 2, pick.sum())
    for cutoff in (np.inf, 1.5):
        cpu = ln.shortest_paths(sigma, seeds, 0.03, connectivity=conn, mask=mask, cutoff=cutoff, backend="cpu")
        gpu = ln.shortest_paths(sigma, seeds, 0.03, connectivity=conn, mask=mask, cutoff=cutoff, backend="gpu")
        either = np.where(np.isfinite(cpu), cpu, gpu)
        gap = np.abs(np.where(np.isfinite(either), either, 0) - cutoff)
        near_cut = np.isfinite(either) & (gap < 1e-5 * max(1.0, cutoff))
        ok = ~near_cut  # a value within rounding of the cutoff may fall on either side of it
        assert rel_max(gpu[ok], cpu[ok]) <= 1e-5
        assert np.isfinite(cpu).sum() > cpu.size // 20
        assert not np.isfinite(gpu[~mask]).any()


def _bake_pair(ln, v, t, **kw):
    lights = [{"type": "SUN", "direction": [0.3, -1.0, 0.2], "strength": 3.0},
              {"type": "POINT", "position": (v.max(0) * 1.5).tolist(), "strength": 2.0}]
    ext = float((v.max(0) - v.min(0)).max())
    media = {"sigma_t": [40 / ext, 60 / ext, 90 / ext], "ior": 1.4}
    out = {}
    for b in ("cpu", "gpu"):
        out[b] = bake_kw(ln, v, t, lights, media=media, backend=b, return_volume=True, **kw)
    return out["cpu"], out["gpu"]


@pytest.mark.parametrize("mesh,res", [("bunny.ply", 40), ("dragon_5k.ply", 40)])
def test_bake_matches_cpu(ln, mesh_dir, mesh, res):
    v, t = read_ply(os.path.join(mesh_dir, mesh))
    cpu, gpu = _bake_pair(ln, v, t, resolution=res)
    assert np.array_equal(np.asarray(cpu["grid"].solid), np.asarray(gpu["grid"].solid))
    # Paths: float accumulation on the GPU against double on the CPU. Seeds -ln(P) are negative
    # where the irradiance is above 1 W/m^2, so values near 0 are differences of O(1) terms: the
    # error is relative to max(|n|, 1) (cancellation, docs/gpu.md).
    assert rel_max(gpu["paths"], cpu["paths"], floor=1.0) <= 1e-5
    # Radiance: the path error times GLSL exp's error; both flush below FLT_MIN.
    assert rel_max(gpu["volume"], cpu["volume"], floor=1e-30) <= 5e-5
    # Sampled values: double weights on both sides; the field itself carries the volume's error.
    assert rel_max(gpu["radiance"], cpu["radiance"], floor=1e-6) <= 5e-5
    assert np.asarray(cpu["radiance"]).max() > 0
    for k in ("solve_ms", "radiance_ms", "sample_ms"):
        assert gpu["times"][k] > 0


def test_bake_is_bitwise_deterministic(ln, mesh_dir):
    v, t = read_ply(os.path.join(mesh_dir, "bunny.ply"))
    lights = [{"type": "SUN", "direction": [0.0, -1.0, 0.3], "strength": 2.0}]
    runs = [bake_kw(ln, v, t, lights, media={"sigma_t": 8.0}, resolution=32, backend="gpu", return_volume=True)
            for _ in range(2)]
    for key in ("radiance", "paths", "volume"):
        assert np.asarray(runs[0][key]).tobytes() == np.asarray(runs[1][key]).tobytes(), key


@pytest.mark.parametrize("several", [False, True])
def test_calibrated_model_matches_cpu(ln, mesh_dir, several):
    """model='calibrated' (the add-on's presets): fitted edge extinction and the normalization N of
    the seeds, per medium (per voxel with several media), as the CPU bake applies them."""
    v, t = read_ply(os.path.join(mesh_dir, "bunny.ply"))
    ext = float((v.max(0) - v.min(0)).max())
    media = [{"sigma_t": [40 / ext, 60 / ext, 90 / ext], "albedo": [0.9, 0.8, 0.7], "ior": 1.4},
             {"sigma_t": 70 / ext, "albedo": 0.95, "ior": 1.3}]
    kw = dict(media=media if several else media[:1], resolution=32, model="calibrated", return_volume=True)
    if several:
        kw["triangle_media"] = (np.arange(len(t)) % 5 == 0).astype(np.int32)
    lights = [{"type": "SUN", "direction": [0.3, -1.0, 0.2], "strength": 3.0}]
    cpu = bake_kw(ln, v, t, lights, backend="cpu", **kw)
    gpu = bake_kw(ln, v, t, lights, backend="gpu", **kw)
    paper = bake_kw(ln, v, t, lights, backend="gpu", **dict(kw, model="paper"))
    assert np.asarray(cpu["radiance"]).max() > 0
    assert rel_max(gpu["paths"], cpu["paths"], floor=1.0) <= 1e-5
    assert rel_max(gpu["radiance"], cpu["radiance"], floor=1e-6) <= 5e-5
    assert rel_max(paper["radiance"], cpu["radiance"], floor=1e-6) > 1e-2  # the model did change something


def test_fallback_message_when_the_backend_is_unavailable():
    # A fresh process: the worker thread and its context are created once per process.
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import numpy as np, lucent_native as ln\n"
            "try:\n    ln.shortest_paths(np.ones((4,4,4),np.float32), np.zeros((4,4,4),np.float32), 1.0, "
            "backend='gpu')\n"
            "except RuntimeError as e:\n    print('RuntimeError:', e); sys.exit(0)\n"
            "sys.exit(1)\n")
    env = dict(os.environ, LUCENT_GPU="off")
    r = subprocess.run([sys.executable, "-c", code, _native_dir()], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "LUCENT_GPU=off" in r.stdout


def test_every_stage_runs_on_gpu_and_reports_its_time(ln, mesh_dir):
    """gpu::bake voxelizes, rasterizes the RSMs and injects on the GPU (docs/gpu.md): the grid is
    the CPU's voxel for voxel (surface flags too) and every stage reports a time."""
    v, t = read_ply(os.path.join(mesh_dir, "bunny.ply"))
    cpu, gpu = _bake_pair(ln, v, t, resolution=32)
    for k in ("solid", "surface"):
        assert np.array_equal(np.asarray(getattr(cpu["grid"], k)), np.asarray(getattr(gpu["grid"], k))), k
    for k in ("voxelize_ms", "rsm_ms", "inject_ms", "solve_ms", "radiance_ms", "sample_ms"):
        assert gpu["times"][k] > 0, k


@pytest.mark.parametrize("channels", [1, 3])
def test_spot_area_several_media_and_density_match_cpu(ln, mesh_dir, channels):
    """The light types of rsm.cpp, per-triangle IORs (several media: the medium is built on the CPU
    from the GPU's mask) and a density field, against the CPU bake."""
    v, t = read_ply(os.path.join(mesh_dir, "dragon_5k.ply"))
    lo, hi = v.min(0), v.max(0)
    c, ext = (lo + hi) / 2, float((hi - lo).max())
    lights = [{"type": "SPOT", "position": (c + [ext, 0.2 * ext, 0.6 * ext]).tolist(),
               "direction": (-np.array([ext, 0.2 * ext, 0.6 * ext])).tolist(), "strength": 3.0,
               "spot_angle": 1.0, "spot_blend": 0.4, "color": [1.0, 0.7, 0.4]},
              {"type": "AREA", "position": (c + [0, 0, ext]).tolist(), "direction": [0, 0, -1], "strength": 2.0,
               "area_u": [0.2 * ext, 0, 0], "area_v": [0, 0.1 * ext, 0], "area_samples": 2}]
    media = [{"sigma_t": [40 / ext, 60 / ext, 90 / ext], "ior": 1.3}, {"sigma_t": 120 / ext, "ior": 1.5}]
    tri_media = (np.arange(len(t)) % 7 == 0).astype(np.int32)
    dens = np.random.default_rng(3).uniform(0.5, 2.0, (6, 6, 6)).astype(np.float32)
    kw = dict(media=media, triangle_media=tri_media, density=dens, density_origin=(lo - 0.05 * ext).tolist(),
              density_voxel_size=1.1 * ext / 6, resolution=32, channels=channels, return_volume=True)
    cpu = bake_kw(ln, v, t, lights, backend="cpu", **kw)
    gpu = bake_kw(ln, v, t, lights, backend="gpu", **kw)
    assert np.asarray(cpu["radiance"]).max() > 0
    assert rel_max(gpu["paths"], cpu["paths"], floor=1.0) <= 1e-5
    assert rel_max(gpu["radiance"], cpu["radiance"], floor=1e-6) <= 5e-5


def test_odd_edge_mesh_votes_on_the_gpu_like_the_cpu(ln):
    """A box with its top removed has boundary edges: Auto picks the three-axis vote, which the GPU
    backend runs in voxelize_vote.comp (ties by the winding number on the host, docs/gpu.md)."""
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 0.5)], np.float32)
    t = np.array([[0, 2, 1], [1, 2, 3], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6],
                  [1, 3, 5], [3, 7, 5]], np.int32)  # no +z face
    lights = [{"type": "SUN", "direction": [0.2, 0.1, -1.0], "strength": 2.0}]
    kw = dict(media={"sigma_t": 30.0}, resolution=24, return_volume=True, points=v * 0.9 + 0.05)
    cpu = bake_kw(ln, v, t, lights, backend="cpu", **kw)
    gpu = bake_kw(ln, v, t, lights, backend="gpu", **kw)
    assert cpu["grid"].inside_test == gpu["grid"].inside_test == "vote"
    assert np.array_equal(np.asarray(cpu["grid"].solid), np.asarray(gpu["grid"].solid))
    assert np.asarray(cpu["radiance"]).max() > 0
    assert rel_max(gpu["paths"], cpu["paths"], floor=1.0) <= 1e-5
    assert rel_max(gpu["radiance"], cpu["radiance"], floor=1e-6) <= 5e-5


def test_gpu_bake_can_be_cancelled(ln, mesh_dir):
    v, t = read_ply(os.path.join(mesh_dir, "bunny.ply"))
    with pytest.raises(ln.Cancelled):
        bake_kw(ln, v, t, [{"type": "SUN"}], resolution=32, backend="gpu", progress=lambda f: True)
    # the worker is usable afterwards
    r = bake_kw(ln, v, t, [{"type": "SUN"}], resolution=16, backend="gpu")
    assert np.asarray(r["radiance"]).max() > 0


def test_medium_source_and_inclusion_match_cpu(ln):
    """A REST_FIELD source and an inclusion, evaluated by the engine on the CPU from the GPU's mask:
    the GPU bake gives the CPU's density voxel for voxel and its radiance within tolerance."""
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import media_drift  # (bar_mesh, bend)
    rest, t = media_drift.bar_mesh(L=1.0, w=0.1, n=20)
    v = media_drift.bend(rest.astype(np.float64), np.radians(60)).astype(np.float32)
    lo, hi = rest.min(0) - 0.02, rest.max(0) + 0.02
    data = np.random.default_rng(5).uniform(0.2, 3.0, (10, 5, 5)).astype(np.float32)
    M = np.diag(list((hi - lo) / (np.array(data.shape) - 1)) + [1.0])
    M[:3, 3] = lo
    vi, ti = media_drift.bar_mesh(L=0.2, w=0.05, n=2)
    vi = (vi - vi.mean(0) + v[np.argmin(np.abs(v[:, 0] - np.median(v[:, 0])))]).astype(np.float32)
    src = ln.MediumSource(kind="REST_FIELD", rest_vertices=rest.astype(np.float32), data=data, index_to_world=M,
                          inclusions=[(vi, ti, (0.5, 2.0, 3.0))])
    light = ln.Light(type="SUN", direction=(0.3, -0.2, -1.0), strength=2.0)
    out = {}
    for b in ("CPU", "GPU"):
        # The calibrated model (the optical paths of the tolerance below); test_diffusion.py compares
        # the backends under the diffusion model, whose solvers differ (CG and V-cycles).
        params = ln.BakeParams(resolution=32, backend=b, return_volume=True, model="calibrated")
        out[b] = ln.bake(v, t, [light], [ln.Medium(sigma_t=(30.0, 40.0, 60.0), albedo=0.9)], params, medium=src)
    np.testing.assert_array_equal(out["GPU"]["density"], out["CPU"]["density"])
    assert np.asarray(out["CPU"]["radiance"]).max() > 0
    assert rel_max(out["GPU"]["paths"], out["CPU"]["paths"], floor=1.0) <= 1e-5
    assert rel_max(out["GPU"]["radiance"], out["CPU"]["radiance"], floor=1e-6) <= 5e-5
