"""Per-frame cost of the per-pixel write-back (issue 10) at 64^3 and 128^3, inside Blender:
padding and packing (the engine's pad_grid / pack_slices), composing the scene atlas, the texture
upload (Image.pixels.foreach_set) and the placement properties, plus the node group's one-time
set-up and its reuse. Median of 5 frames after one warm-up.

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

from lucent import bridge  # noqa: E402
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
