"""Issue 12's fidelity scenes, built the way an artist builds them: the material is the only input.
Each object is lit from behind; Cycles renders the material itself (the converged reference) and
Lucent, enabled on the object with every setting at its default (Scene > Lucent untouched: the
Preview preset, diffusion model, per pixel), bakes it through the add-on's own operator. Lucent's
light is then rendered alone (the 'Lucent Preview Grid' group as the only shader, no bounces)
through the same camera. Writes the table of docs/fidelity_hetero.md, "Artist-built scenes".

    blender -b --factory-startup -noaudio --python-exit-code 1 --python bench/fidelity/artist_scenes.py \
        -- [--scenes volume marble skin] [--samples N] [--doc]
The add-on comes from build/addon (make build). References are cached in bench/fidelity/cache
(git-ignored) under a digest of the scene's builder source, the samples and the film.

Scenes (metres, scale_length 1, world black, a sun of 10 W/m^2 from behind and 20 degrees above):
  * volume: a UV sphere r = 5 cm, Surface unlinked, Principled Volume Color (0.95, 0.92, 0.85),
    Density = Texture Coordinate Object -> Noise (scale 25) -> Color Ramp (0.42: 0.3 .. 0.62: 1.0)
    -> Math x 150 (45 .. 150 1/m), Anisotropy 0.
  * marble: a 8 x 8 x 2 cm tile, Principled BSDF (Random Walk, Subsurface 1, Specular 0.5 as
    added), Subsurface Color = Wave (bands, scale 6, distortion 8, Generated) -> Color Ramp
    (veins (0.35, 0.33, 0.3) .. body (0.92, 0.9, 0.86)), Subsurface Radius (0.012, 0.009, 0.006) m.
  * skin: Suzanne 6 cm wide (subdivided once, its UV map), Principled BSDF (Random Walk, Subsurface 1),
    Subsurface Color = Image Texture by UV of a 128 x 128 image this script paints (skin tone with
    blotches and freckles) and packs, Subsurface Radius (0.01, 0.002, 0.001) m.
"""

import argparse
import hashlib
import inspect
import json
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CACHE = os.environ.get('LUCENT_FID_CACHE', os.path.join(HERE, 'cache'))
DOC = os.path.join(ROOT, 'docs', 'fidelity_hetero.md')
BEGIN, END = '<!-- artist_scenes.py: begin -->', '<!-- artist_scenes.py: end -->'
sys.path.insert(0, HERE)
import blender_driver  # noqa: E402  (the harness's render-and-read helper)
import metrics  # noqa: E402  (numpy only)

SUN = 10.0  # W/m^2
BIN = 2     # errors on 2 x 2 pixel blocks, as docs/fidelity.md


def _args():
    argv = sys.argv[sys.argv.index('--') + 1:] if '--' in sys.argv else []
    p = argparse.ArgumentParser()
    p.add_argument('--scenes', nargs='+', default=['volume', 'marble', 'skin'])
    p.add_argument('--samples', type=int, default=0, help='Cycles samples (0: each scene\'s own)')
    p.add_argument('--film', type=int, nargs=2, default=(80, 60))
    p.add_argument('--doc', action='store_true', help='write the table into docs/fidelity_hetero.md')
    p.add_argument('--json', default='', help='also write the rows here')
    p.add_argument('--presets', nargs='+', default=['default'],
                   help="'default' (Scene > Lucent untouched: the goal runs) and/or quality presets (e.g. FINAL)")
    p.add_argument('--per-pixel-colour', action='store_true', help='the diagnostic of per_pixel_colour()')
    p.add_argument('--levels', type=float, nargs='+', default=[0.02, 0.25, 0.5, 0.75, 0.98],
                   help='quantiles of the pixels\' colours baked by the diagnostic')
    return p.parse_args(argv)


def _enable_addon():
    import addon_utils
    path = os.environ.get('LUCENT_ADDON_PATH', os.path.join(ROOT, 'build', 'addon'))
    if path not in sys.path:
        sys.path.insert(0, path)
    if addon_utils.enable('lucent', default_set=True, handle_error=None) is None:
        raise RuntimeError(f"could not enable the add-on from {path} (make build)")


def _clear():
    if 'lucent' in sys.modules:
        from lucent import handlers
        handlers.reset()
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.lights, bpy.data.materials, bpy.data.cameras,
                 bpy.data.node_groups, bpy.data.images, bpy.data.worlds):
        for idb in list(coll):
            coll.remove(idb)


def _stage(film, size, target=(0.0, 0.0, 0.0)):
    """Black world, the sun behind the object (travelling toward the camera at -y, from 20 degrees
    above), an orthographic camera framing `size` metres, the film."""
    sc = bpy.context.scene
    sc.unit_settings.scale_length = 1.0
    w = bpy.data.worlds.new('black')
    w.use_nodes = False
    w.color = (0.0, 0.0, 0.0)
    sc.world = w
    ld = bpy.data.lights.new('sun', 'SUN')
    ld.energy = SUN
    ld.angle = math.radians(0.5)
    lo = bpy.data.objects.new('sun', ld)
    sc.collection.objects.link(lo)
    lo.rotation_euler = Vector((0.0, -1.0, -math.tan(math.radians(20)))).to_track_quat('-Z', 'Y').to_euler()
    cd = bpy.data.cameras.new('cam')
    cd.type = 'ORTHO'
    cd.ortho_scale = size
    cd.clip_start, cd.clip_end = 1e-3, 100.0
    co = bpy.data.objects.new('cam', cd)
    sc.collection.objects.link(co)
    co.location = Vector(target) + Vector((0.0, -1.0, 0.0))
    co.rotation_euler = (Vector(target) - co.location).to_track_quat('-Z', 'Y').to_euler()
    sc.camera = co
    r = sc.render
    r.resolution_x, r.resolution_y = film
    r.resolution_percentage = 100
    r.film_transparent = True
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    r.image_settings.color_mode = 'RGBA'
    r.threads_mode = 'FIXED'
    r.threads = 2
    sc.view_settings.view_transform = 'Standard'
    sc.view_settings.look = 'None'
    return sc


def _ramp(t, stops):
    ramp = t.nodes.new('ShaderNodeValToRGB')
    els = ramp.color_ramp.elements
    while len(els) < len(stops):
        els.new(0.5)
    for el, (pos, col) in zip(els, stops):
        el.position, el.color = pos, tuple(col) + (1.0,)
    return ramp


# ---------------------------------------------------------------------------------------------
# The scenes: each returns (object, samples) with the scene staged.

def build_volume(film):
    sc = _stage(film, 0.13)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.05, segments=48, ring_count=24)
    ob = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    m = bpy.data.materials.new('veined fog')
    m.use_nodes = True
    t = m.node_tree
    t.nodes.remove(t.nodes['Principled BSDF'])
    pv = t.nodes.new('ShaderNodeVolumePrincipled')
    pv.inputs['Color'].default_value = (0.95, 0.92, 0.85, 1.0)
    coord = t.nodes.new('ShaderNodeTexCoord')
    noise = t.nodes.new('ShaderNodeTexNoise')
    noise.inputs['Scale'].default_value = 25.0
    ramp = _ramp(t, [(0.42, (0.3,) * 3), (0.62, (1.0,) * 3)])
    mul = t.nodes.new('ShaderNodeMath')
    mul.operation = 'MULTIPLY'
    mul.inputs[1].default_value = 150.0
    t.links.new(coord.outputs['Object'], noise.inputs['Vector'])
    t.links.new(noise.outputs['Fac'], ramp.inputs['Fac'])
    t.links.new(ramp.outputs['Color'], mul.inputs[0])
    t.links.new(mul.outputs[0], pv.inputs['Density'])
    t.links.new(pv.outputs['Volume'], t.nodes['Material Output'].inputs['Volume'])
    ob.data.materials.append(m)
    c = sc.cycles
    c.max_bounces = c.volume_bounces = 256  # converged multiple scattering (Cycles' default volume_bounces is 0)
    c.transparent_max_bounces = 16
    return ob, 2048


def _sss(name, radius):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    p = m.node_tree.nodes['Principled BSDF']
    p.subsurface_method = 'RANDOM_WALK'
    p.inputs['Subsurface'].default_value = 1.0
    p.inputs['Subsurface Radius'].default_value = radius
    return m, p


def build_marble(film):
    _stage(film, 0.1)
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    ob = bpy.context.active_object
    ob.scale = (0.08, 0.02, 0.08)  # the tile faces the camera (-y)
    bpy.ops.object.transform_apply(scale=True)
    m, p = _sss('marble', (0.012, 0.009, 0.006))
    t = m.node_tree
    wave = t.nodes.new('ShaderNodeTexWave')
    wave.inputs['Scale'].default_value = 6.0
    wave.inputs['Distortion'].default_value = 8.0
    wave.inputs['Detail'].default_value = 3.0
    ramp = _ramp(t, [(0.0, (0.35, 0.33, 0.3)), (0.35, (0.92, 0.9, 0.86))])
    t.links.new(wave.outputs['Fac'], ramp.inputs['Fac'])
    t.links.new(ramp.outputs['Color'], p.inputs['Subsurface Color'])
    ob.data.materials.append(m)
    return ob, 2048


def skin_image(size=128, seed=3):
    """A skin-tone image: base (0.8, 0.5, 0.4), large redder and paler blotches, darker freckles."""
    rng = np.random.default_rng(seed)
    y, x = (np.mgrid[0:size, 0:size] + 0.5) / size
    base = np.array([0.8, 0.5, 0.4])
    img = np.tile(base, (size, size, 1))
    for _ in range(12):
        cx, cy, r = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.08, 0.2)
        w = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))[..., None]
        tone = np.array([0.9, 0.45, 0.38]) if rng.uniform() < 0.5 else np.array([0.85, 0.65, 0.55])
        img = img * (1 - 0.7 * w) + tone * 0.7 * w
    for _ in range(80):
        cx, cy, r = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.006, 0.015)
        w = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))[..., None]
        img = img * (1 - 0.8 * w) + np.array([0.45, 0.22, 0.15]) * 0.8 * w
    im = bpy.data.images.new('skin_albedo', size, size, alpha=False)
    im.colorspace_settings.name = 'sRGB'
    lin = np.clip(img, 0, 1)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    im.pixels[:] = np.concatenate([srgb, np.ones((size, size, 1))], -1).astype(np.float32).ravel()
    im.pack()
    return im


def build_skin(film):
    _stage(film, 0.075)
    bpy.ops.mesh.primitive_monkey_add(size=0.06 / 1.367)  # 6 cm wide; Suzanne faces -y, the camera
    ob = bpy.context.active_object
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.mesh.subdivide(number_cuts=1)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.ops.object.shade_smooth()
    m, p = _sss('skin', (0.01, 0.002, 0.001))
    t = m.node_tree
    tex = t.nodes.new('ShaderNodeTexImage')
    tex.image = skin_image()
    t.links.new(tex.outputs['Color'], p.inputs['Subsurface Color'])
    t.links.new(tex.outputs['Color'], p.inputs['Base Color'])
    ob.data.materials.append(m)
    return ob, 2048


BUILDERS = {'volume': build_volume, 'marble': build_marble, 'skin': build_skin}


# ---------------------------------------------------------------------------------------------
# Renders

def _render(sc, samples, path):
    c = sc.cycles
    sc.render.engine = 'CYCLES'
    c.device = 'CPU'
    c.samples = samples
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = 0
    return blender_driver.render_pixels(sc, path)


def _key(name, samples, film):
    src = inspect.getsource(BUILDERS[name]) + inspect.getsource(_stage) + inspect.getsource(skin_image)
    raw = json.dumps([name, samples, list(film), bpy.app.version_string, src])
    return f"artist_{name}_{hashlib.sha1(raw.encode()).hexdigest()[:12]}"


def reference(name, sc, samples, film):
    """Cycles' render of the material itself, cached: (pixels, seconds)."""
    key = _key(name, samples, film)
    npy, js = os.path.join(CACHE, key + '.npy'), os.path.join(CACHE, key + '.json')
    if os.path.exists(npy) and os.path.exists(js):
        with open(js) as f:
            return np.load(npy), json.load(f)['render_s']
    os.makedirs(CACHE, exist_ok=True)
    px, dt = _render(sc, samples, os.path.join(CACHE, key + '.tmp.exr'))
    np.save(npy, px)
    with open(js, 'w') as f:
        json.dump({'scene': name, 'samples': samples, 'film': list(film), 'render_s': dt}, f)
    return px, dt


def lucent(sc, ob):
    """Bake Frame's synchronous path (pipeline.bake_frame with the preferences, as the operator runs
    it) at the scene's defaults, then Lucent's light alone: (pixels, times dict, notes, job)."""
    from lucent import pipeline, preferences, volume_texture
    ob.lucent.enabled = True
    t0 = time.perf_counter()
    fr = pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get(), prefs=preferences.get(bpy.context))
    wall = 1000.0 * (time.perf_counter() - t0)
    if fr.status.get(ob.name) != 'baked':
        raise RuntimeError(f"'{ob.name}' not baked: {fr.status} {fr.messages}")
    times = {'operator_ms': wall, 'engine_ms': fr.times['total'], 'medium_source_ms': fr.medium_source_ms,
             'solve_ms': fr.times['solve']}
    job = fr.jobs[ob.name]
    own = list(ob.data.materials)
    m = bpy.data.materials.new('lucent alone')
    m.use_nodes = True
    t = m.node_tree
    t.nodes.clear()
    out = t.nodes.new('ShaderNodeOutputMaterial')
    g = t.nodes.new('ShaderNodeGroup')
    g.node_tree = volume_texture.preview_group()
    t.links.new(g.outputs['Shader'], out.inputs['Surface'])
    ob.data.materials.clear()
    ob.data.materials.append(m)
    bounces = (sc.cycles.max_bounces, sc.cycles.volume_bounces)
    sc.cycles.max_bounces = sc.cycles.volume_bounces = 0  # the emission seen directly
    px, _ = _render(sc, 16, os.path.join(CACHE, 'artist_lucent.tmp.exr'))
    sc.cycles.max_bounces, sc.cycles.volume_bounces = bounces
    ob.data.materials.clear()
    for mm in own:
        ob.data.materials.append(mm)
    return px, times, list(fr.messages), job


def binned(px, b=BIN):
    h, w = (px.shape[0] // b) * b, (px.shape[1] // b) * b
    return px[:h, :w].reshape(h // b, b, w // b, b, 4).mean(axis=(1, 3))


def compare(luc, ref):
    """rel-L1, rel-L1 after the best exposure (least-squares scale), the scale, per-channel level
    (sum Cycles / sum Lucent) and the luminance correlation, on the lit pixels of the 2 x 2 bins."""
    lb, rb = binned(luc), binned(ref)
    mask = metrics.lit_mask(rb) & (lb[..., 3] >= 0.99)
    e = metrics.errors(lb, rb, mask)
    R, X = rb[..., :3][mask].astype(np.float64), lb[..., :3][mask].astype(np.float64)
    level = R.sum(0) / np.maximum(X.sum(0), 1e-30)
    corr = float(np.corrcoef(R.mean(1), X.mean(1))[0, 1]) if mask.sum() > 2 else float('nan')
    return dict(e, level=[float(v) for v in level], corr=corr, pixels=int(mask.sum()),
                hue=metrics.hue_error(lb, rb, mask))


def _swap(ob, m):
    ob.data.materials.clear()
    ob.data.materials.append(m)


def colour_image(sc, ob, m):
    """What Cycles' Subsurface Color is at each pixel: its texture chain as Emission, no bounces."""
    own = ob.data.materials[0]
    m2 = m.copy()
    t = m2.node_tree
    src = t.nodes['Principled BSDF'].inputs['Subsurface Color'].links[0].from_socket
    em = t.nodes.new('ShaderNodeEmission')
    t.links.new(src, em.inputs['Color'])
    t.links.new(em.outputs['Emission'], t.nodes['Material Output'].inputs['Surface'])
    _swap(ob, m2)
    bounces = sc.cycles.max_bounces
    sc.cycles.max_bounces = 0
    px, _ = _render(sc, 16, os.path.join(CACHE, 'artist_colour.tmp.exr'))
    sc.cycles.max_bounces = bounces
    _swap(ob, own)
    return px


def per_pixel_colour(sc, ob, ref, quantiles=(0.02, 0.25, 0.5, 0.75, 0.98)):
    """Diagnostic (docs/fidelity_hetero.md): Cycles' random walk starts at the camera's shading point
    and uses that point's Subsurface Color for the whole walk, so a back-lit pixel is the homogeneous
    material of its own colour. Bake the material homogeneous at the colours of the quantiles of the
    pixels' colours (unlinked, every other input kept), and give each pixel and channel the bake of
    its own colour, interpolated in ln L between the two nearest. Returns compare() of that image."""
    m = ob.data.materials[0]
    col = colour_image(sc, ob, m)[..., :3]
    mask = metrics.lit_mask(ref)
    levels = np.quantile(col[mask], quantiles, axis=0)  # (K, 3)
    bakes = []
    for c in levels:
        mk = m.copy()
        p = mk.node_tree.nodes['Principled BSDF']
        for sock in ('Subsurface Color', 'Base Color'):
            for link in list(p.inputs[sock].links):
                mk.node_tree.links.remove(link)
            p.inputs[sock].default_value = tuple(float(x) for x in c) + (1.0,)
        _swap(ob, mk)
        bakes.append(lucent(sc, ob)[0])
    _swap(ob, m)
    stack = np.log(np.maximum(np.stack(bakes)[..., :3], 1e-12))  # (K, H, W, 3)
    out = bakes[0].copy()
    for ch in range(3):
        x = np.clip(col[..., ch], levels[0, ch], levels[-1, ch])
        k = np.clip(np.searchsorted(levels[:, ch], x) - 1, 0, len(levels) - 2)
        x0, x1 = levels[k, ch], levels[k + 1, ch]
        w = np.where(x1 > x0, (x - x0) / np.maximum(x1 - x0, 1e-12), 0.0)
        lo = np.take_along_axis(stack[..., ch], k[None], 0)[0]
        hi = np.take_along_axis(stack[..., ch], (k + 1)[None], 0)[0]
        out[..., ch] = np.exp(lo + w * (hi - lo))
    np.save(os.path.join(CACHE, 'artist_per_pixel_colour.npy'), out)
    e = compare(out, ref)
    return {'rel_l1': e['rel_l1'], 'si_rel_l1': e['si_rel_l1'], 'scale': e['scale'], 'level': e['level'],
            'levels': levels.tolist()}


def run(name, args, preset):
    _clear()
    ob, samples = BUILDERS[name](tuple(args.film))
    samples = args.samples or samples
    sc = bpy.context.scene
    ref, ref_s = reference(name, sc, samples, tuple(args.film))
    if preset != 'default':
        sc.lucent.preset = preset
    elif sc.lucent.preset != 'PREVIEW':  # a preset run went first in this process: not the defaults any more
        raise RuntimeError("run the 'default' rows before the presets' (--presets default FINAL)")
    luc, times, notes, job = lucent(sc, ob)
    print('[artist] medium', job.media, job.medium.kind if job.medium is not None else None, flush=True)
    np.save(os.path.join(CACHE, f"artist_{name}_lucent.npy"), luc)  # the last run's images, to look at
    np.save(os.path.join(CACHE, f"artist_{name}_cycles.npy"), ref)
    row = dict(scene=name, preset=preset, samples=samples, film=list(args.film), cycles_s=ref_s, notes=notes,
               **times, **compare(luc, ref))
    row['exposure_stops'] = math.log2(row['scale']) if row['scale'] > 0 else float('nan')
    if args.per_pixel_colour and name in ('marble', 'skin') and preset == 'default':
        row['per_pixel_colour'] = per_pixel_colour(sc, ob, ref, tuple(args.levels))
    print('[artist]', json.dumps(row), flush=True)
    return row


def table(rows, args):
    import lucent
    lines = [BEGIN, '',
             f"Blender {bpy.app.version_string}, Cycles CPU (2 threads), {args.film[0]}x{args.film[1]} px, errors on "
             "2 x 2 bins of the lit pixels (docs/fidelity.md's metrics); Lucent "
             f"{'.'.join(map(str, lucent.bl_info['version']))}: 'default' is Scene > Lucent untouched (Preview: "
             "diffusion, 64 voxels, per pixel; the goal rows), FINAL the Final preset (128 voxels). Exposure: "
             "log2 of the best scale (stops Lucent's image needs). Level: Cycles / Lucent summed per channel (R, G, "
             "B). Times: Cycles' render, Lucent's Bake Frame operator (wall) and the engine's "
             "total, on the shared 2-core machine.", '',
             '| scene | Lucent | rel-L1 | rel-L1 best exposure | exposure (stops) | level R, G, B | pixel corr. | '
             'hue (deg) | Cycles spp | Cycles (s) | Bake Frame (ms) | engine (ms) | pixels |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['scene']} | {r['preset']} | {r['rel_l1']:.3f} | {r['si_rel_l1']:.3f} | "
                     f"{r['exposure_stops']:+.2f} | "
                     f"{', '.join(f'{v:.2f}' for v in r['level'])} | {r['corr']:.3f} | {r['hue']:.1f} | "
                     f"{r['samples']} | {r['cycles_s']:.1f} | {r['operator_ms']:.0f} | {r['engine_ms']:.0f} | "
                     f"{r['pixels']} |")
    diag = [r for r in rows if 'per_pixel_colour' in r]
    if diag:
        lines += ['', 'Diagnostic (`--per-pixel-colour`, `per_pixel_colour()`): each pixel and channel given the '
                  'homogeneous bake of its own Subsurface Color (5 bakes at the 2/25/50/75/98 % quantiles of the '
                  'pixels\' colours, interpolated in ln L):', '',
                  '| scene | rel-L1 | rel-L1 best exposure | level R, G, B |', '|---|---|---|---|']
        for r in diag:
            d = r['per_pixel_colour']
            lines.append(f"| {r['scene']} | {d['rel_l1']:.3f} | {d['si_rel_l1']:.3f} | "
                         f"{', '.join(f'{v:.2f}' for v in d['level'])} |")
    lines += ['', END]
    return '\n'.join(lines)


def write_doc(text):
    with open(DOC) as f:
        doc = f.read()
    if BEGIN in doc and END in doc:
        doc = doc[:doc.index(BEGIN)] + text + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip('\n') + '\n\n## Artist-built scenes (issue 12)\n\n' + text + '\n'
    with open(DOC, 'w') as f:
        f.write(doc)


def main():
    args = _args()
    _enable_addon()
    rows = [run(name, args, preset) for preset in args.presets for name in args.scenes]
    text = table(rows, args)
    print(text)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(rows, f, indent=1)
    if args.doc:
        write_doc(text)


if __name__ == '__main__':
    main()
