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
    uv, tris = sequence.attach_uvs("evaluated", ob, bpy.context.evaluated_depsgraph_get())
    vuv = np.zeros((len(ob.data.vertices), 2))
    vuv[tris.ravel()] = uv.reshape(-1, 2)
    field = np.c_[2.0 * vuv[:, 0], 0.5 + vuv[:, 1], vuv[:, 0] * 0.25 + vuv[:, 1] * 3.0].astype(np.float32)
    size = 64
    path = export.write_exr_frame(str(tmp_path), ob.name, 3, uv, tris, field, size=size)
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


def test_sequence_bake_exports_exr_that_loads_with_the_cached_values(scene, tmp_path):
    C.demo_scene()
    out = str(tmp_path)
    job = sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=out, exr=True, exr_size=64).prepare()
    job.run()
    ob = bpy.data.objects["Suzanne"]
    assert all(os.path.isfile(export.exr_path(out, "Suzanne", f)) for f in (1, 2, 3))

    # EXR: the file holds the cached radiance rasterized over Suzanne's UVs.
    scene.frame_set(2)
    dg = bpy.context.evaluated_depsgraph_get()
    uv, uv_triangles = sequence.attach_uvs("evaluated", ob, dg)
    rad, status = cache.lookup(out, "Suzanne", 2)
    assert status == "hit"
    px = load_pixels(export.exr_path(out, "Suzanne", 2))
    want = export.rasterize_uv(uv, uv_triangles, rad, 64)
    np.testing.assert_allclose(px, want, atol=1e-6)
    assert px[..., 3].mean() > 0.2 and px[..., :3].max() > 0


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
