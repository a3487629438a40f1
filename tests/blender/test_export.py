"""Exports: the radiance volume as an OpenVDB sequence that loads as a Blender Volume where it was
baked, and the UV-space OpenEXR sequence that loads back with the same values (issue 3)."""
import os

import numpy as np

import _seq_common as C

C.enable()

import bpy  # noqa: E402
from lucent import cache, export, sequence  # noqa: E402


def load_pixels(path):
    img = bpy.data.images.load(path, check_existing=False)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)


def test_exr_of_a_linear_field_loads_back_exactly(scene, tmp_path):
    # A 6x6 grid whose per-vertex values are linear in UV: every covered pixel must hold the
    # field at its own UV, so both the rasterizer and the file round trip are checked.
    for o in list(bpy.context.scene.objects):
        bpy.data.objects.remove(o)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=2.0, calc_uvs=True)
    ob = bpy.context.active_object
    uv, tris = sequence.attach_uvs(ob, bpy.context.evaluated_depsgraph_get())
    vuv = np.zeros((len(ob.data.vertices), 2))
    vuv[tris.ravel()] = uv.reshape(-1, 2)
    field = np.c_[2.0 * vuv[:, 0], 0.5 + vuv[:, 1], vuv[:, 0] * 0.25 + vuv[:, 1] * 3.0].astype(np.float32)
    size = 64
    path = export.write_exr_frame(str(tmp_path), ob.name, 3, export.uv_texture(uv, field[tris], size))
    assert path.endswith("_0003.exr") and os.path.isfile(path)
    px = load_pixels(path)
    assert px.shape == (size, size, 4)
    ys, xs = np.mgrid[0:size, 0:size]
    u, v = (xs + 0.5) / size, (ys + 0.5) / size
    want = np.stack([2.0 * u, 0.5 + v, 0.25 * u + 3.0 * v], -1)
    cov = px[..., 3] == 1.0
    lo, hi = uv.reshape(-1, 2).min(0), uv.reshape(-1, 2).max(0)
    inside = (u > lo[0]) & (u < hi[0]) & (v > lo[1]) & (v < hi[1])
    assert cov[inside].all()
    np.testing.assert_allclose(px[cov][:, :3], want[cov], atol=2e-6)


def _surface_points(uv, points, texels, size):
    """The surface point of each texel (row y, column x), found apart from the engine's rasterizer:
    the barycentric point of the first UV triangle that holds the texel centre (numpy, all triangles
    at once per texel). uv (T,3,2), points (T,3,3); texels (K,2) of (y, x). Returns (K,3), NaN where
    no triangle holds it."""
    out = np.full((len(texels), 3), np.nan)
    a, b, c = uv[:, 0], uv[:, 1], uv[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    ok = np.abs(det) > 1e-12
    for n, (y, x) in enumerate(texels):
        q = np.array([(x + 0.5) / size, (y + 0.5) / size])
        with np.errstate(divide='ignore', invalid='ignore'):
            w1 = ((q[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (q[1] - a[:, 1])) / det
            w2 = ((b[:, 0] - a[:, 0]) * (q[1] - a[:, 1]) - (q[0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        w0 = 1 - w1 - w2
        hit = np.flatnonzero(ok & (w0 > 1e-6) & (w1 > 1e-6) & (w2 > 1e-6))
        if len(hit):
            t = hit[-1]  # the rasterizer's rule: the last triangle in order wins
            out[n] = w0[t] * points[t, 0] + w1[t] * points[t, 1] + w2[t] * points[t, 2]
    return out


def test_sequence_bake_exports_the_grid_at_each_texel_surface_point(scene, tmp_path):
    """The UV-space EXR of a sequence frame holds the radiance grid sampled at each texel's surface
    point: checked on texels of Suzanne against the engine's grid sampler at points found apart
    from the rasterizer."""
    from lucent import bridge, gather, volume_texture
    C.demo_scene()
    out = str(tmp_path)
    results = {}

    def keep(job, settings, progress=None):
        res = bridge.bake(job, settings, progress)
        results[(bpy.context.scene.frame_current, job.object)] = (job, res)
        return res

    job = sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=out, exr=True, exr_size=64, baker=keep).prepare()
    job.run()
    ob = bpy.data.objects["Suzanne"]
    assert all(os.path.isfile(export.exr_path(out, "Suzanne", f)) for f in (1, 2, 3))
    scene.frame_set(2)
    bjob, res = results[(2, "Suzanne")]
    uv, uv_triangles = sequence.attach_uvs(ob, bpy.context.evaluated_depsgraph_get())
    px = load_pixels(export.exr_path(out, "Suzanne", 2))
    covered = np.argwhere(px[..., 3] == 1.0)
    assert len(covered) > 0.2 * 64 * 64 and px[..., :3].max() > 0
    texels = covered[np.random.default_rng(0).choice(len(covered), 200, replace=False)]
    points = _surface_points(uv, bjob.vertices[uv_triangles], texels, 64)
    found = ~np.isnan(points[:, 0])
    assert found.sum() > 150  # texels on a triangle edge may belong to a neighbour: skipped
    e = volume_texture.grid_entry(ob, res)
    g = res["grid"]
    padded = bridge.pad_grid(np.asarray(e["volume"], np.float32), e["mask"])
    M = np.eye(4)
    M[:3, :3] *= g.voxel_size
    M[:3, 3] = np.asarray(g.origin) + 0.5 * g.voxel_size
    want = bridge.native().sample_grid(padded, M, points[found].astype(np.float32))
    got = px[texels[found, 0], texels[found, 1], :3]
    print(f"RESULT exr texels vs grid at the surface point: max |diff| {np.abs(got - want).max():.3g}, "
          f"max value {want.max():.3g}, {found.sum()} texels, unit scale {gather.unit_scale(scene)}")
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6 * max(want.max(), 1e-6))


def test_sequence_bake_exports_a_vdb_sequence_that_loads_as_a_volume(scene, tmp_path):
    C.demo_scene()
    out = str(tmp_path)
    sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=out, vdb=True).prepare().run()

    # VDB: a Volume datablock on the sequence, with the grids, placed where the grid was baked.
    first = export.vdb_path(out, "Suzanne", 1)
    assert first.endswith("_0001.vdb")
    assert all(os.path.isfile(export.vdb_path(out, "Suzanne", f)) for f in (1, 2, 3))
    vol = bpy.data.volumes.new("lucent_test_volume")
    vol.filepath = first
    vol.is_sequence = True
    vol.frame_start = 1
    vol.frame_duration = 3
    vob = bpy.data.objects.new("lucent_test_volume", vol)
    scene.collection.objects.link(vob)
    scene.frame_set(3)
    bpy.context.evaluated_depsgraph_get()
    assert vol.grids.load()
    assert os.path.basename(vol.grids.frame_filepath) == os.path.basename(export.vdb_path(out, "Suzanne", 3))
    names = {g.name: g for g in vol.grids}
    assert {"radiance", "density"} <= set(names)
    grid = cache.read_manifest(out, 3)["objects"]["Suzanne"]["grid"]
    m = np.array([list(r) for r in names["radiance"].matrix_object], float).reshape(4, 4)
    vs, origin = grid["voxel_size"], np.array(grid["origin"])
    # OpenVDB index (i,j,k) is a voxel centre; ours is at origin + (i + 0.5) * voxel_size (grid.h).
    np.testing.assert_allclose(np.diag(m)[:3], [vs, vs, vs], rtol=1e-5)
    np.testing.assert_allclose(m[:3, 3], origin + 0.5 * vs, atol=1e-5 * (1 + np.abs(origin).max()))
    assert names["radiance"].channels == 3
    bpy.data.objects.remove(vob)
    bpy.data.volumes.remove(vol)
