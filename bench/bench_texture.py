"""Per-frame cost of the write-back (issue 10), inside Blender. Per pixel at 64^3 and 128^3:
padding and packing (the engine's pad_grid / pack_slices), composing the scene atlas, the texture
upload (Image.pixels.foreach_set) and the placement properties, plus the node group's one-time
set-up and its reuse. Per vertex: the proxy and its Geometry Nodes modifier (vertex_proxy.py),
written and evaluated. The UV-space export (export.py through ln.rasterize_uv) on Suzanne.
Median of 5 frames after one warm-up. Prints the tables of bench/results.md, "Per-pixel write-back".

  env -u DISPLAY EGL_PLATFORM=surfaceless blender -b --factory-startup -noaudio \\
      --python bench/bench_texture.py -- [--addon build/addon]
"""

import os
import statistics
import sys
import time

import bpy
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
args = sys.argv[sys.argv.index('--') + 1:] if '--' in sys.argv else []
addon = args[args.index('--addon') + 1] if '--addon' in args else os.path.join(ROOT, 'build', 'addon')
sys.path.insert(0, addon)
sys.path.insert(0, os.path.join(ROOT, 'tests', 'blender'))

from lucent import bridge, export, sequence, writeback  # noqa: E402
from lucent import volume_texture as vt  # noqa: E402

ln = bridge.native()
native = all(hasattr(ln, f) for f in ('pad_grid', 'pack_slices'))
if native:
    pad, pack = (lambda v, m: ln.pad_grid(v, m)), ln.pack_slices
else:  # the numpy references of the tests, labelled as such in the output
    import _grid_reference as ref
    pad, pack = ref.pad, ref.pack


def sphere_grid(n):
    """An n^3 grid with a ball of medium (radius 0.4 n) holding smooth radiance."""
    i, j, k = np.meshgrid(*(np.arange(n, dtype=np.float32),) * 3, indexing='ij')
    r = np.sqrt((i - n / 2) ** 2 + (j - n / 2) ** 2 + (k - n / 2) ** 2)
    mask = r < 0.4 * n
    vol = np.stack([np.exp(-k / n), np.exp(-2 * k / n), np.exp(-4 * k / n)], -1).astype(np.float32)
    vol[~mask] = 0
    return vol, mask


def median_ms(f, reps=5):
    f()
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ts)


ob = bpy.data.objects.new('bench', bpy.data.meshes.new('bench'))
bpy.context.scene.collection.objects.link(ob)
t = time.perf_counter()
vt.preview_group()
group_ms = (time.perf_counter() - t) * 1e3
group_again_ms = median_ms(vt.preview_group)
print(f"pad/pack: {'engine (lucent_native)' if native else 'numpy reference (engine functions not bound)'}")
print(f"node group: first build {group_ms:.2f} ms ({len(bpy.data.node_groups[vt.GROUP].nodes)} nodes), "
      f"reuse {group_again_ms:.3f} ms")
print('| grid | atlas | pad ms | pack ms | compose ms | upload ms | placement ms | write-back total ms |')
print('|---|---|---|---|---|---|---|---|')
def row(n):
    vol, mask = sphere_grid(n)
    padded = pad(vol, mask)
    atlas, layout = pack(padded)
    pad_ms = median_ms(lambda: pad(vol, mask))
    pack_ms = median_ms(lambda: pack(padded))
    compose_ms = median_ms(lambda: vt.compose([atlas]))
    rgba = vt.compose([atlas])[0]
    upload_ms = median_ms(lambda: vt.upload(rgba))
    entry = [{'object': ob, 'volume': vol, 'mask': mask, 'origin': (0, 0, 0), 'voxel_size': 0.01}]
    total_ms = median_ms(lambda: vt.write_grids(entry, pad, pack, keep=False))
    values = vt.placement((0, 0, 0), 0.01, (n,) * 3, layout, (0, 0), (rgba.shape[1], rgba.shape[0]))
    place_ms = median_ms(lambda: vt.set_placement(ob, values))
    print(f'| {n}^3 | {rgba.shape[1]}x{rgba.shape[0]} | {pad_ms:.1f} | {pack_ms:.1f} | {compose_ms:.1f} | '
          f'{upload_ms:.1f} | {place_ms:.3f} | {total_ms:.1f} |')


for n in (64, 128):
    row(n)


def per_vertex(subdivisions):
    """The per-vertex write-back of an ico sphere: the proxy written, then the object evaluated
    (the modifier copies the attribute) and the attribute read back from the evaluated mesh."""
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=subdivisions)
    o = bpy.context.active_object
    n = len(o.data.vertices)
    rad = np.random.default_rng(0).random((n, 3), dtype=np.float32)

    def write_and_evaluate():
        writeback.write_radiance(o, rad)
        me = o.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        assert len(me.attributes[writeback.ATTRIBUTE].data) == n
    print(f'| {n} | {median_ms(write_and_evaluate):.1f} |')
    bpy.data.objects.remove(o)


print()
print('| vertices | per-vertex write-back + evaluation ms |')
print('|---|---|')
for s in (5, 7):
    per_vertex(s)


def uv_export(size):
    """The UV-space texture of Suzanne (Subdivision 2) sampled from a 64^3 grid around it."""
    vol, mask = sphere_grid(64)
    sample = export.grid_sampler(vol, mask, (-1.5, -1.5, -1.5), 3.0 / 64)
    corner = np.ascontiguousarray(points[uv_tris], np.float32)
    tex_ms = median_ms(lambda: export.uv_texture(uv, rad_v[uv_tris], size))
    grid_ms = median_ms(lambda: export.grid_texture(uv, corner, sample, size))
    print(f'| {len(uv_tris)} | {size}^2 | {tex_ms:.1f} | {grid_ms:.1f} |')


bpy.ops.mesh.primitive_monkey_add()
monkey = bpy.context.active_object
monkey.modifiers.new('sub', 'SUBSURF').levels = 2
dg = bpy.context.evaluated_depsgraph_get()
uv, uv_tris = sequence.attach_uvs(monkey, dg)
points = writeback.evaluated_positions(monkey, dg)
rad_v = np.abs(points)
print()
print('| triangles | texture | per-vertex values ms | grid at texel surface points ms |')
print('|---|---|---|---|')
for size in (256, 1024):
    uv_export(size)
