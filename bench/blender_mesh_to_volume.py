"""Times Blender's own Mesh to Volume modifier (OpenVDB, filled interior) on a PLY mesh at a voxel size.

Run: blender -b --factory-startup --python bench/blender_mesh_to_volume.py -- MESH.ply VOXEL_SIZE REPEATS
Prints one line: JSON {"seconds": [...], "active_voxels": N}.
"""
import json
import sys
import time

import bpy

sys.path.insert(0, __file__.rsplit('/', 1)[0])
from meshes import read_ply  # noqa: E402

path, voxel_size, repeats = sys.argv[sys.argv.index('--') + 1:][:3]
voxel_size, repeats = float(voxel_size), int(repeats)
V, F = read_ply(path)
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
me = bpy.data.meshes.new('m')
me.from_pydata(V.tolist(), [], F.tolist())
mesh_ob = bpy.data.objects.new('mesh', me)
bpy.context.scene.collection.objects.link(mesh_ob)
vol = bpy.data.volumes.new('v')
vol_ob = bpy.data.objects.new('vol', vol)
bpy.context.scene.collection.objects.link(vol_ob)
mod = vol_ob.modifiers.new('m2v', 'MESH_TO_VOLUME')
mod.object = mesh_ob
mod.resolution_mode = 'VOXEL_SIZE'
mod.use_fill_volume = True
times = []
active = 0
for r in range(repeats):
    # A new voxel size each time forces a full re-evaluation of the modifier.
    mod.voxel_size = voxel_size * (1 + 1e-6 * (r + 1))
    t0 = time.perf_counter()
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = vol_ob.evaluated_get(dg)
    grids = ev.data.grids
    grids.load()
    times.append(time.perf_counter() - t0)
print('RESULT ' + json.dumps({'seconds': times, 'grids': len(grids)}))
