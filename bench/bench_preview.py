"""A live-preview frame in Blender against the engine's bake (issue 16): dragon_100k at 64^3 per
vertex (or per pixel: --surface PIXEL), deformed every frame by an animated Wave modifier (a
deforming mesh: same topology, new positions), the live preview on, frame after frame through
scene.frame_set as playback does.

Per frame: the whole frame_set (Blender's evaluation, the add-on's handler and its write-back, and
the evaluation of what the write-back changed) plus anything left to evaluate before a redraw; the
add-on's steps as the panel shows them (gather, engine call, write-back); the engine's own total.
Blender's share alone is frame_set with the preview off. Prints one line, RESULT {json};
bench/bench_engine.py runs it and writes the table.

  env -u DISPLAY EGL_PLATFORM=surfaceless blender -b --factory-startup -noaudio \\
      --python bench/bench_preview.py -- [--addon build/addon] [--frames 24] [--surface VERTEX|PIXEL]
"""

import json
import os
import sys
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
args = sys.argv[sys.argv.index('--') + 1:] if '--' in sys.argv else []
addon = args[args.index('--addon') + 1] if '--addon' in args else os.path.join(ROOT, 'build', 'addon')
frames = int(args[args.index('--frames') + 1]) if '--frames' in args else 24
sys.path.insert(0, addon)
sys.path.insert(0, HERE)

import addon_utils  # noqa: E402

from meshes import read_ply  # noqa: E402


def spread(xs):
    a = np.asarray(xs, dtype=float)
    return [float(np.median(a)), float(np.percentile(a, 25)), float(np.percentile(a, 75))]


def scene_with_dragon():
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    sc = bpy.context.scene
    V, F = read_ply(os.path.join(ROOT, '..', 'shared', 'meshes', 'dragon_100k.ply'))
    # Ten times the file's size (about 2 m long): the Wave's default height is then a small bend.
    me = bpy.data.meshes.new('dragon')
    me.from_pydata((V * 10.0).tolist(), [], F.tolist())
    ob = bpy.data.objects.new('dragon', me)
    sc.collection.objects.link(ob)
    m = bpy.data.materials.new('wax')
    m.use_nodes = True
    p = m.node_tree.nodes['Principled BSDF']
    p.inputs['Subsurface'].default_value = 1.0
    p.inputs['Subsurface Radius'].default_value = (0.03, 0.015, 0.008)
    me.materials.append(m)
    wave = ob.modifiers.new('wave', 'WAVE')  # moves with the frame by itself (time offset)
    wave.height, wave.width, wave.speed = 0.02, 0.5, 0.05
    sun = bpy.data.objects.new('sun', bpy.data.lights.new('sun', 'SUN'))
    sun.data.energy = 5.0
    sc.collection.objects.link(sun)
    sc.render.engine = 'BLENDER_EEVEE'
    return sc, ob


def main():
    wait_policy = os.environ.get('OMP_WAIT_POLICY', '(unset)')  # as Blender's libgomp read it at start
    addon_utils.enable('lucent', default_set=True, handle_error=None)
    from lucent import bridge
    sc, ob = scene_with_dragon()
    s = sc.lucent
    s.surface = args[args.index('--surface') + 1] if '--surface' in args else 'VERTEX'
    s.resolution = 64
    s.debounce = 0.0
    ob.lucent.enabled = True
    sc.frame_set(1)
    blender = []  # the preview off: what Blender's frame change costs by itself
    for f in range(2, 2 + frames):
        t0 = time.perf_counter()
        sc.frame_set(f)
        bpy.context.evaluated_depsgraph_get()
        blender.append((time.perf_counter() - t0) * 1e3)
    s.live_preview = True
    sc.frame_set(1)  # the first bake: the workspace's first frame, the group and the proxy made
    load_before = round(os.getloadavg()[0], 2)
    rows = {k: [] for k in ('frame_ms', 'gather_ms', 'engine_call_ms', 'engine_ms', 'writeback_ms', 'blender_ms')}
    profile = None
    if '--profile' in args:  # the frames under cProfile, the top entries to stderr (the times then include it)
        import cProfile
        profile = cProfile.Profile()
        profile.enable()
    for f in range(2, 2 + frames):
        t0 = time.perf_counter()
        sc.frame_set(f)
        # Anything the write-back left tagged is evaluated before the viewport would draw.
        bpy.context.evaluated_depsgraph_get()
        rows['frame_ms'].append((time.perf_counter() - t0) * 1e3)
        if s.last_frame != f:
            raise RuntimeError(f"frame {f} was not baked: {s.last_message}")
        # The rest of the frame: Blender's evaluation of it and, after the handler, the evaluation
        # of what the write-back changed (per vertex: the object's modifier stack again).
        rows['blender_ms'].append(rows['frame_ms'][-1] - s.time_gather - s.time_engine_call - s.time_writeback)
        rows['gather_ms'].append(s.time_gather)
        rows['engine_call_ms'].append(s.time_engine_call)
        rows['engine_ms'].append(s.time_total)
        rows['writeback_ms'].append(s.time_writeback)
    if profile is not None:
        import pstats
        profile.disable()
        pstats.Stats(profile, stream=sys.stderr).sort_stats('cumulative').print_stats(40)
    out = {k: spread(v) for k, v in rows.items()}
    out.update(blender_eval_ms=spread(blender), frames=frames, load_before=load_before,
               load_after=round(os.getloadavg()[0], 2), workspace_mib=bridge.workspace_bytes() / 2**20,
               omp_wait_policy=wait_policy)
    s.live_preview = False
    print('RESULT ' + json.dumps(out))


main()
