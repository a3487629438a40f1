"""Heterogeneous rows of the fidelity table (issue 5): Cycles renders a Principled Volume inside the
mesh whose density is the same field Lucent bakes, and Lucent's baked radiance is rendered as
emission through the same camera. Writes docs/fidelity_hetero.md (relative L1 and times).

    blender -b --factory-startup -noaudio --python-exit-code 1 --python bench/fidelity/hetero_scenes.py \
        -- [--samples 64] [--film 64 48] [--resolution 48]
LUCENT_BUILD: the build holding lucent_native (default build, i.e. build/native). Renders are tiny on purpose.

Scenes (each also baked homogeneous, density 1, for the "next to the homogeneous" column):
  * gradient slab: 0.2 x 0.2 x 0.03 m, sigma_t(x) = s0 * (0.25 + 1.75 (x + 0.1) / 0.2), lit from
    above, seen from below (transmission across the gradient).
  * marble block: 0.12 m cube, density = the Wave-texture marble field of addon/fields.py
    (marble_field_group / marble_shader_nodes: the same nodes in Geometry Nodes and in the shader),
    lit from the side, seen at an angle.
The Cycles material has no surface shader (index-matched boundary, ior 1), so Lucent bakes with
ior 1 too: the comparison isolates the medium, not the Fresnel model.
"""

import argparse
import importlib.util
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import blender_driver  # noqa: E402  (the harness's render-and-read helper)


def _args():
    argv = sys.argv[sys.argv.index('--') + 1:] if '--' in sys.argv else []
    p = argparse.ArgumentParser()
    p.add_argument('--samples', type=int, default=64)
    p.add_argument('--film', type=int, nargs=2, default=(64, 48))
    p.add_argument('--resolution', type=int, default=48)
    p.add_argument('--models', nargs='+', default=['paper', 'calibrated'])
    p.add_argument('--out', default=os.path.join(ROOT, 'docs', 'fidelity_hetero.md'))
    return p.parse_args(argv)


def _native():
    build = os.environ.get('LUCENT_BUILD', os.path.join(ROOT, 'build'))
    if not os.path.isabs(build):
        build = os.path.join(ROOT, build)
    for d in (os.path.join(build, 'native'), build):
        if os.path.isdir(d) and any(f.startswith('lucent_native') for f in os.listdir(d)):
            sys.path.insert(0, d)
            break
    import lucent_native
    return lucent_native


def _media_module():
    """addon/fields.py on its own (bpy only, no sibling imports: marble field, field evaluation)."""
    spec = importlib.util.spec_from_file_location('lucent_fields', os.path.join(ROOT, 'addon', 'fields.py'))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


SIGMA0 = 60.0    # 1/m
ALBEDO = 0.9


def _reset(film):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    world = bpy.data.worlds.new('black')
    world.use_nodes = True
    world.node_tree.nodes['Background'].inputs['Strength'].default_value = 0.0
    sc.world = world
    r = sc.render
    r.resolution_x, r.resolution_y = film
    r.resolution_percentage = 100
    r.film_transparent = True
    r.threads_mode = 'FIXED'
    r.threads = 2
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    sc.view_settings.view_transform = 'Standard'
    return sc


def _box(size, name='subject'):
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    ob = bpy.context.active_object
    ob.name = name
    ob.scale = size
    bpy.ops.object.transform_apply(scale=True)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=8)
    bpy.ops.object.mode_set(mode='OBJECT')
    return ob


def _sun(sc, direction, strength):
    ld = bpy.data.lights.new('sun', 'SUN')
    ld.energy = strength
    ld.angle = math.radians(0.5)
    lo = bpy.data.objects.new('sun', ld)
    sc.collection.objects.link(lo)
    lo.rotation_euler = Vector(direction).normalized().to_track_quat('-Z', 'Y').to_euler()
    return lo


def _camera(sc, location, target, ortho):
    cd = bpy.data.cameras.new('cam')
    cd.type = 'ORTHO'
    cd.ortho_scale = ortho
    co = bpy.data.objects.new('cam', cd)
    sc.collection.objects.link(co)
    co.location = location
    co.rotation_euler = (Vector(target) - Vector(location)).to_track_quat('-Z', 'Y').to_euler()
    sc.camera = co


def _volume_material(density_socket_fn):
    """Material: no surface, Principled Volume with Density = SIGMA0 * field(Object coordinates)."""
    m = bpy.data.materials.new('hetero')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new('ShaderNodeOutputMaterial')
    vol = nt.nodes.new('ShaderNodeVolumePrincipled')
    vol.inputs['Color'].default_value = (ALBEDO, ALBEDO, ALBEDO, 1.0)
    vol.inputs['Absorption Color'].default_value = (0.0, 0.0, 0.0, 1.0)
    tc = nt.nodes.new('ShaderNodeTexCoord')
    field = density_socket_fn(nt, tc.outputs['Object'])
    mul = nt.nodes.new('ShaderNodeMath')
    mul.operation = 'MULTIPLY'
    mul.inputs[1].default_value = SIGMA0
    nt.links.new(field, mul.inputs[0])
    nt.links.new(mul.outputs[0], vol.inputs['Density'])
    nt.links.new(vol.outputs['Volume'], out.inputs['Volume'])
    return m


def _gradient_nodes(nt, coord):
    sep = nt.nodes.new('ShaderNodeSeparateXYZ')
    f = nt.nodes.new('ShaderNodeMath')
    f.operation = 'MULTIPLY_ADD'                    # 0.25 + 1.75 (x + 0.1) / 0.2 = 8.75 x + 1.125
    f.inputs[1].default_value = 8.75
    f.inputs[2].default_value = 1.125
    nt.links.new(coord, sep.inputs[0])
    nt.links.new(sep.outputs['X'], f.inputs[0])
    return f.outputs[0]


def _render(sc, samples, path):
    sc.render.engine = 'CYCLES'
    cy = sc.cycles
    cy.device = 'CPU'
    cy.samples = samples
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.seed = 0
    cy.max_bounces = 64
    cy.volume_bounces = 64
    cy.transparent_max_bounces = 16
    px, dt = blender_driver.render_pixels(sc, path)
    return px[::-1].copy(), dt  # back to Blender's row order (row 0 at the bottom), as used here


def _mesh_arrays(ob):
    me = ob.data
    me.calc_loop_triangles()
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get('co', co)
    tri = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get('vertices', tri)
    M = np.array(ob.matrix_world)
    co = co.reshape(-1, 3) @ M[:3, :3].T.astype(np.float32) + M[:3, 3].astype(np.float32)
    return np.ascontiguousarray(co, np.float32), tri.reshape(-1, 3)


def _lucent(ln, ob, lo, field_fn, resolution, model='paper'):
    """Bake with density = field at the bake grid's voxel centres (object = world here); returns
    (radiance per vertex, times dict, field ms)."""
    import sys as _s  # noqa: F401
    sys.path.insert(0, os.path.join(ROOT, 'addon'))
    import units  # bpy-free
    V, T = _mesh_arrays(ob)
    light, _ = units.light_to_engine('SUN', lo.data.energy, (1.0, 1.0, 1.0), [list(r) for r in lo.matrix_world])
    medium = {'sigma_t': SIGMA0, 'albedo': ALBEDO, 'ior': 1.0}
    kw = dict(resolution=resolution, channels=1, model=model)
    t0 = time.perf_counter()
    dens = None
    if field_fn is not None:
        g = ln.voxelize(V, T, resolution=resolution)
        idx = np.indices(g.shape).reshape(3, -1).T
        centres = g.origin + (idx + 0.5) * g.voxel_size
        dens = np.maximum(field_fn(centres), 0).astype(np.float32).reshape(g.shape)
        kw.update(density=dens, density_origin=g.origin, density_voxel_size=g.voxel_size)
    field_ms = 1000 * (time.perf_counter() - t0)
    r = blender_driver.engine_calls.bake_kw(ln, V, T, [light], medium, **kw)
    return r['radiance'], r['times'], field_ms


def _emission_render(sc, ob, rad, samples, path):
    me = ob.data
    n = len(me.vertices)
    rad = np.repeat(np.asarray(rad, np.float32).reshape(n, -1)[:, :1], 3, axis=1)
    attr = me.attributes.get('lucent_radiance') or me.attributes.new('lucent_radiance', 'FLOAT_COLOR', 'POINT')
    attr.data.foreach_set('color', np.c_[rad, np.ones(n, np.float32)].ravel())
    m = bpy.data.materials.new('emission')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new('ShaderNodeOutputMaterial')
    em = nt.nodes.new('ShaderNodeEmission')
    at = nt.nodes.new('ShaderNodeAttribute')
    at.attribute_name = 'lucent_radiance'
    nt.links.new(at.outputs['Color'], em.inputs['Color'])
    nt.links.new(em.outputs['Emission'], out.inputs['Surface'])
    me.materials.clear()
    me.materials.append(m)
    sc.cycles.max_bounces = 0
    return _render(sc, samples, path)


def rel_l1(a, b):
    m = (a[..., 3] > 0.5) & (b[..., 3] > 0.5)
    if not m.any():
        return float('nan')
    return float(np.abs(a[m, :3] - b[m, :3]).sum() / max(np.abs(b[m, :3]).sum(), 1e-12))


def run_scene(name, build, args, ln, tmp):
    rows = []
    for hetero in (True, False):
        sc = _reset(args.film)
        ob, lo, shader_field, np_field = build(sc)
        field = shader_field if hetero else (lambda nt, c: _const(nt, 1.0))
        ob.data.materials.append(_volume_material(field))
        ref, t_cyc = _render(sc, args.samples, os.path.join(tmp, 'ref.exr'))
        for model in args.models:
            try:
                rad, times, field_ms = _lucent(ln, ob, lo, np_field if hetero else None, args.resolution, model)
            except Exception as e:  # noqa: BLE001  (e.g. a model not built yet): report, keep going
                print(f'[hetero] {name} {model}: {e}', flush=True)
                continue
            luc, _ = _emission_render(sc, ob, rad, 1, os.path.join(tmp, 'luc.exr'))
            ob.data.materials.clear()
            ob.data.materials.append(bpy.data.materials['hetero'])
            # Lucent's emission is in radiance units; compare after the best global scale as well.
            m = (luc[..., 3] > 0.5) & (ref[..., 3] > 0.5)
            dot = float((ref[m, :3] * luc[m, :3]).sum())
            s = dot / max(float((luc[m, :3] ** 2).sum()), 1e-20) if m.any() else float('nan')
            scaled = luc.copy()
            scaled[..., :3] *= s
            # Pixel correlation of luminance: does the pattern (gradient, veins) match, whatever the level?
            corr = float(np.corrcoef(luc[m, :3].mean(1), ref[m, :3].mean(1))[0, 1]) if m.sum() > 2 else float('nan')
            # Column profile (image x) of each, normalised to its own mean: the shape of the gradient.
            cols = [c for c in range(ref.shape[1]) if m[:, c].sum() > 2]
            pick = [cols[int(round(f * (len(cols) - 1)))] for f in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)] if cols else []
            def prof(img, m=m, pick=pick):
                return np.array([img[m[:, c], c, :3].mean() for c in pick])
            pr, pl = prof(ref), prof(luc)
            profile = ' '.join(f'{a / pr.mean():.2f}/{b / pl.mean():.2f}' for a, b in zip(pr, pl)) if pick else ''
            rows.append(dict(scene=name, medium='heterogeneous' if hetero else 'homogeneous', model=model, corr=corr,
                             profile=profile,
                             l1=rel_l1(luc, ref), l1_scaled=rel_l1(scaled, ref), scale=s,
                             cycles_s=t_cyc, bake_ms=times['total_ms'], medium_ms=times['medium_ms'],
                             field_ms=field_ms, pixels=int(m.sum())))
            print('[hetero]', rows[-1], flush=True)
    return rows


def _const(nt, v):
    n = nt.nodes.new('ShaderNodeValue')
    n.outputs[0].default_value = v
    return n.outputs[0]


def build_slab(sc):
    ob = _box((0.2, 0.2, 0.03))
    lo = _sun(sc, (0, 0, -1), 3.0)
    _camera(sc, (0, 0, -1.0), (0, 0, 0), 0.26)     # from below: transmitted light
    np_field = lambda p: 8.75 * p[:, 0] + 1.125   # noqa: E731
    return ob, lo, _gradient_nodes, np_field


def build_marble(media):
    def build(sc):
        ob = _box((0.12, 0.12, 0.12))
        lo = _sun(sc, (-1, 0.3, -0.4), 3.0)
        _camera(sc, (0.8, -0.8, 0.6), (0, 0, 0), 0.26)
        group = media.marble_field_group()
        return ob, lo, (lambda nt, c: media.marble_shader_nodes(nt, c)), (lambda p: media.evaluate_field(group, p)[0])
    return build


def main():
    args = _args()
    ln = _native()
    media = _media_module()
    import tempfile
    tmp = tempfile.mkdtemp(prefix='lucent_hetero_')
    rows = run_scene('gradient slab', build_slab, args, ln, tmp)
    rows += run_scene('marble block', build_marble(media), args, ln, tmp)
    lines = [
        '# Fidelity: heterogeneous rows (issue 5)', '',
        'Written by `bench/fidelity/hetero_scenes.py` (see its docstring for the scenes). Cycles: a Principled',
        'Volume inside the mesh (no surface shader, so ior 1) with density = sigma0 * field(Object coordinates),',
        f'sigma0 = {SIGMA0} 1/m, albedo {ALBEDO}, {args.samples} samples, {args.film[0]}x{args.film[1]} px, CPU, '
        '2 threads.',
        f'Lucent: models {", ".join(args.models)}, {args.resolution} voxels on the longest side, luminance channel, '
        'the field sampled',
        'at the bake grid\'s voxel centres, rendered as emission through the same camera. Relative L1 over pixels',
        'covered in both images; "scaled" after the single best global scale of Lucent\'s image (shape of the',
        'light distribution, not its level); "pixel corr." is the correlation of pixel luminance between the two',
        'images (1: the same pattern). Times on this shared 2-core machine.', '',
        '| scene | medium | Lucent model | rel. L1 | rel. L1 scaled | scale | pixel corr. | Cycles (s) | '
        'Lucent bake (ms) | medium stage (ms) | field eval (ms) | pixels |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['scene']} | {r['medium']} | {r['model']} | {r['l1']:.3f} | {r['l1_scaled']:.3f} | "
                     f"{r['scale']:.3g} | {r['corr']:.3f} | {r['cycles_s']:.1f} | {r['bake_ms']:.1f} | "
                     f"{r['medium_ms']:.2f} | {r['field_ms']:.1f} | {r['pixels']} |")
    lines += ['', 'Column profiles across the image (6 columns, left to right), each image normalised to its own',
              'mean, as Cycles/Lucent:', '', '| scene | medium | model | profile |', '|---|---|---|---|']
    lines += [f"| {r['scene']} | {r['medium']} | {r['model']} | {r['profile']} |" for r in rows]
    lines += ['', '## Reading (of the run recorded when this file was committed; rerun to refresh the tables)', '',
              '* The field reaches both renderers the same way: in the marble block the pixel correlation with',
              '  Cycles is about 0.72-0.75 and close to the homogeneous block\'s 0.77-0.79, and the scaled L1 barely',
              '  moves (0.18 -> 0.22), so the veins add little error of their own at this size.',
              '* The gradient slab shows the model\'s limit, not the source\'s: Lucent treats sigma_t as loss',
              '  (n = integral of sigma_t; Eq. 1-3), so an 8x density gradient across a 3 cm, albedo-0.9 slab gives',
              '  it a ~17x brightness ratio between the columns at 20% and 100%, where Cycles, dominated by',
              '  scattering (absorption depth 0.05-0.4), shows ~1.2x plus darkening at the open sides (light',
              '  leaking out), which the emission model has no notion of. The direction agrees (brighter where',
              '  the medium is thin); the calibrated model halves the exaggeration (scaled L1 0.59 -> 0.38).',
              '* Absolute levels (unscaled L1) are off by a factor of 3-8 for every row, heterogeneous or not:',
              '  that is the radiance normalization (issue 4), not this issue.']
    # The artist-built scenes' section (artist_scenes.py, issue 12) is that script's: keep it.
    keep = ''
    if os.path.exists(args.out):
        with open(args.out) as f:
            old = f.read()
        if '## Artist-built scenes' in old:
            keep = '\n' + old[old.index('## Artist-built scenes'):]
    with open(args.out, 'w') as f:
        f.write('\n'.join(lines) + '\n' + keep)
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
