"""World and emissive-mesh rows of the fidelity table (issue 14): Cycles (converged), EEVEE (its own
translucency) and Lucent through the add-on's frame pipeline, the same camera. Writes
docs/fidelity_world.md (relative L1 against Cycles, times, and what the world became).

    nice -n 15 blender -b --factory-startup -noaudio --python-exit-code 1 \
        --python bench/fidelity/world_scenes.py -- [--samples 1024] [--film 64 48] [--scenes constant hdri ...]
LUCENT_ADDON_PATH: the assembled add-on (default build/addon, made by `make build`).

Two subjects, with no lamp: the harness's sphere_side (scenes.py: r = 2 cm, Subsurface 1, Random Walk,
Specular 0), seen from +z, and its shell_ear (a 3 mm thick spherical cap, convex side to the camera,
where light crosses the shell). Scenes:
  * constant: a Background of one colour (0.8, 0.9, 1.0), strength 1.
  * hdri: an equirectangular OpenEXR that this script writes (256 x 128: a sky gradient and one
    bright disc of 4 degrees radius, 35 degrees up, towards +x -y), through an Environment Texture.
  * sky: Blender's Nishita Sky Texture, sun 30 degrees up, strength 0.05.
  * emitter: a black world and a 4 x 4 cm Emission plane (strength 30) 3 cm beside the sphere,
    facing it, outside the camera's view (a mesh light of another object on the translucent one).
  * sun (the control): a black world and the subject's own harness sun lamp (scenes.py), lit through
    Lucent's lamp path: what the model gives the same subject without the world or emitter paths.
Lucent: the default preset (Preview), surface per vertex, World Light on (World Suns at its default),
or Emissive Meshes on for the emitter scene; its radiance is rendered as emission (Cycles, no
bounces), as blender_driver.py does. Relative L1 over the pixels the sphere covers in both images.
"""

import argparse
import math
import os
import sys
import tempfile
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import blender_driver  # noqa: E402  (scene building, Cycles/EEVEE set-up, render-and-read)
import scenes  # noqa: E402

SCENES = ('constant', 'hdri', 'sky', 'emitter', 'sun')
DISC = {'radius_deg': 4.0, 'elevation_deg': 35.0, 'azimuth_deg': -40.0, 'radiance': 60.0}


def _args():
    argv = sys.argv[sys.argv.index('--') + 1:] if '--' in sys.argv else []
    p = argparse.ArgumentParser()
    p.add_argument('--samples', type=int, default=1024, help='Cycles reference samples')
    p.add_argument('--eevee-samples', type=int, default=64)
    p.add_argument('--film', type=int, nargs=2, default=(64, 48))
    p.add_argument('--scenes', nargs='+', default=list(SCENES))
    p.add_argument('--subjects', nargs='+', default=['sphere', 'shell'], choices=('sphere', 'shell'))
    p.add_argument('--out', default=os.path.join(ROOT, 'docs', 'fidelity_world.md'))
    p.add_argument('--save', default=None, help='folder for the images as .npy (optional)')
    return p.parse_args(argv)


def _addon():
    import addon_utils
    path = os.environ.get('LUCENT_ADDON_PATH', os.path.join(ROOT, 'build', 'addon'))
    if path not in sys.path:
        sys.path.insert(0, path)
    assert addon_utils.enable('lucent', default_set=True, handle_error=None) is not None, path


def synthetic_hdri(path, width=256, height=128):
    """Writes the harness's own HDRI (no download): a sky gradient (ground below the horizon) and one
    bright disc; returns its (H, W, 3) radiance, rows from the bottom (environment.py's order)."""
    from lucent import environment
    d = environment.pixel_directions(height, width)
    z = d[..., 2:3]
    zenith, horizon, ground = np.array([0.15, 0.3, 0.8]), np.array([0.7, 0.75, 0.8]), np.array([0.08, 0.07, 0.06])
    sky = np.where(z > 0, horizon + (zenith - horizon) * np.sqrt(np.clip(z, 0, 1)), ground)
    el, az = math.radians(DISC['elevation_deg']), math.radians(DISC['azimuth_deg'])
    towards = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    disc = (d @ towards) > math.cos(math.radians(DISC['radius_deg']))
    L = sky.astype(np.float32)
    L[disc] = DISC['radiance'] * np.array([1.0, 0.95, 0.85], np.float32)
    img = bpy.data.images.new('fid_synthetic_hdri', width, height, float_buffer=True)
    img.pixels.foreach_set(np.concatenate([L, np.ones((height, width, 1), np.float32)], -1).ravel())
    img.filepath_raw = path
    img.file_format = 'OPEN_EXR'
    img.save()
    bpy.data.images.remove(img)
    return L


def _world(kind, tmp):
    w = bpy.data.worlds.new(f'fid_{kind}')
    w.use_nodes = True
    nt = w.node_tree
    bg = nt.nodes['Background']
    bg.inputs['Strength'].default_value = 1.0
    if kind == 'constant':
        bg.inputs['Color'].default_value = (0.8, 0.9, 1.0, 1.0)
    elif kind == 'hdri':
        path = os.path.join(tmp, 'synthetic_hdri.exr')
        synthetic_hdri(path)
        env = nt.nodes.new('ShaderNodeTexEnvironment')
        env.image = bpy.data.images.load(path)
        nt.links.new(env.outputs['Color'], bg.inputs['Color'])
    elif kind == 'sky':
        sky = nt.nodes.new('ShaderNodeTexSky')
        sky.sky_type = 'NISHITA'
        sky.sun_elevation = math.radians(30.0)
        sky.sun_rotation = math.radians(60.0)
        nt.links.new(sky.outputs['Color'], bg.inputs['Color'])
        bg.inputs['Strength'].default_value = 0.05
    elif kind in ('emitter', 'sun'):
        bg.inputs['Strength'].default_value = 0.0
    return w


def _emitter(sc):
    """A 4 x 4 cm plane at x = 5 cm facing -x (the sphere), Emission strength 30, outside the frame."""
    me = bpy.data.meshes.new('glow')
    s = 0.02
    me.from_pydata([(0.05, -s, -s), (0.05, s, -s), (0.05, s, s), (0.05, -s, s)], [], [(0, 3, 2, 1)])
    ob = bpy.data.objects.new('glow', me)
    sc.collection.objects.link(ob)
    m = bpy.data.materials.new('glow')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.remove(nt.nodes['Principled BSDF'])
    em = nt.nodes.new('ShaderNodeEmission')
    em.inputs['Strength'].default_value = 30.0
    nt.links.new(em.outputs['Emission'], nt.nodes['Material Output'].inputs['Surface'])
    me.materials.append(m)
    ob.visible_camera = False  # Cycles: the plane lights the sphere but is not in the picture
    return ob


def build(kind, subject, film, tmp):
    base = scenes.sphere_side() if subject == 'sphere' else scenes.shell_ear()
    desc = dict(base, name=f'world_{kind}_{subject}', film=tuple(film))
    sc, ob, lo = blender_driver.build_scene(desc)
    if kind != 'sun':
        bpy.data.objects.remove(lo)  # no lamp: the world or the emitter is the only light
    sc.world = _world(kind, tmp)
    if kind == 'emitter':
        _emitter(sc)
    bpy.context.view_layer.update()
    return sc, ob


def lucent(sc, ob, kind):
    """Bakes through the add-on's frame pipeline; returns (per-vertex radiance, FrameResult, lights)."""
    from lucent import gather, pipeline, writeback
    s = sc.lucent
    s.preset = 'PREVIEW'
    s.surface = 'VERTEX'
    s.use_world = kind not in ('emitter', 'sun')
    s.use_emitters = kind == 'emitter'
    ob.lucent.enabled = True
    dg = bpy.context.evaluated_depsgraph_get()
    lights, _ = gather.scene_lights(sc, dg)
    t0 = time.perf_counter()
    fr = pipeline.bake_frame(sc, dg)
    wall = time.perf_counter() - t0
    assert fr.status.get(ob.name) == 'baked', fr.messages
    rad = writeback.read_radiance(ob)
    writeback.remove_radiance(ob)
    writeback.preview_disable(ob)
    return rad, fr, lights, wall


def rel_l1(a, b, m):
    return float(np.abs(a[m, :3] - b[m, :3]).sum() / max(np.abs(b[m, :3]).sum(), 1e-12))


def run(kind, subject, args, tmp):
    row = {'scene': kind, 'subject': subject}
    sc, ob = build(kind, subject, args.film, tmp)
    _addon()  # read_factory_settings in build() resets the add-ons
    blender_driver.setup_cycles(sc, args.samples)
    ref, row['cycles_s'] = blender_driver.render_pixels(sc, os.path.join(tmp, 'ref.exr'))
    blender_driver.setup_cycles(sc, args.samples // 4)
    half, _ = blender_driver.render_pixels(sc, os.path.join(tmp, 'ref4.exr'))
    blender_driver.setup_eevee(sc, args.eevee_samples)
    eevee, row['eevee_s'] = blender_driver.render_pixels(sc, os.path.join(tmp, 'eevee.exr'))
    rad, fr, lights, row['lucent_s'] = lucent(sc, ob, kind)
    row['bake_ms'] = fr.times['total']
    row['rsm_ms'] = fr.times['rsm']
    row['lights'] = len(lights)
    blender_driver.show_per_vertex(ob, {'radiance': rad})
    blender_driver.setup_cycles(sc, 16)
    sc.cycles.max_bounces = 0
    luc, _ = blender_driver.render_pixels(sc, os.path.join(tmp, 'luc.exr'))
    m = (ref[..., 3] > 0.5) & (luc[..., 3] > 0.5)
    row['pixels'] = int(m.sum())
    row['lucent'] = rel_l1(luc, ref, m)
    row['eevee'] = rel_l1(eevee, ref, m)
    row['noise'] = rel_l1(half, ref, m)  # the reference at a quarter of its samples: its own noise scale
    row['level'] = float(luc[m, :3].sum() / max(ref[m, :3].sum(), 1e-12))  # Lucent's mean over Cycles'
    row['eevee_level'] = float(eevee[m, :3].sum() / max(ref[m, :3].sum(), 1e-12))
    s = float((ref[m, :3] * luc[m, :3]).sum() / max((luc[m, :3] ** 2).sum(), 1e-20))
    scaled = luc.copy()
    scaled[..., :3] *= s
    row['lucent_scaled'] = rel_l1(scaled, ref, m)
    if args.save:
        os.makedirs(args.save, exist_ok=True)
        for name, img in (('cycles', ref), ('eevee', eevee), ('lucent', luc)):
            np.save(os.path.join(args.save, f'{kind}_{subject}_{name}.npy'), img)
    print('[world]', row, flush=True)
    return row


READING = """## Reading

(Write what this run shows here: a rerun keeps the Reading of the file it replaces.)"""


def reading(path):
    """The hand-written Reading of the file at path (from its '## Reading' heading on), or the
    placeholder when there is none: a rerun refreshes the table and keeps the analysis."""
    if os.path.exists(path):
        with open(path) as f:
            text = f.read()
        if '## Reading' in text:
            return text[text.index('## Reading'):].rstrip('\n')
    return READING


def write(rows, args):
    lines = [
        '# Fidelity: world and emissive-mesh light (issue 14)', '',
        'Written by `bench/fidelity/world_scenes.py` (its docstring lists the scenes). Subjects: the harness',
        'sphere (r = 2 cm) and shell (3 mm thick cap), Subsurface 1, Random Walk, Specular 0, no lamp; Cycles '
        f'{args.samples} samples (CPU, 4 bounces), EEVEE {args.eevee_samples} samples with its own translucency '
        '(its world probe lights the SSS), ',
        f'Lucent at the default preset (Preview) per vertex, {args.film[0]}x{args.film[1]} px. Relative L1 against '
        'Cycles over the subject\'s pixels; "Cycles noise" is the',
        f'reference at {args.samples // 4} samples against itself at {args.samples}; "level" is the image mean over '
        'Cycles\'; "scaled" is Lucent after its single best scale. Times are wall times on a shared 2-core '
        'machine (other jobs ran beside it).', '',
        '| scene | subject | lights | Lucent rel. L1 | EEVEE rel. L1 | Lucent level | EEVEE level | Lucent scaled | '
        'Cycles noise | Cycles (s) | Lucent frame (s) | bake (ms) | RSM (ms) |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['scene']} | {r['subject']} | {r['lights']} | {r['lucent']:.3f} | {r['eevee']:.3f} | "
                     f"{r['level']:.3f} | {r['eevee_level']:.3f} | {r['lucent_scaled']:.3f} | {r['noise']:.3f} | "
                     f"{r['cycles_s']:.1f} | {r['lucent_s']:.2f} | {r['bake_ms']:.0f} | {r['rsm_ms']:.0f} |")
    lines += ['', reading(args.out)]
    with open(args.out, 'w') as f:
        f.write('\n'.join(lines) + '\n')


def main():
    args = _args()
    tmp = tempfile.mkdtemp(prefix='lucent_world_fid_')
    rows = [run(k, subject, args, tmp) for subject in args.subjects for k in args.scenes]
    write(rows, args)
    print('[world] wrote', args.out, flush=True)


if __name__ == '__main__':
    main()
