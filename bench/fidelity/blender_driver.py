"""Blender side of the fidelity harness: build a scene from its description (scenes.py), render
it with Cycles (random-walk reference), EEVEE (its own subsurface + translucency) or Lucent through
the same camera: 'lucent' (the baked radiance per vertex, the point attribute as emission) or
'lucent_pixel' (the radiance grid per pixel, through the add-on's 'Lucent Preview Grid' node group,
read back from its AOV 'lucent'), and cache the pixels.

Run: blender -b --factory-startup -noaudio --python-exit-code 1 --python blender_driver.py -- JOBS.json
JOBS.json is a list of {'scene': {...}, 'renderer': 'cycles'|'eevee'|'lucent'|'lucent_pixel', 'samples': int,
'bake': {...lucent_native.bake keyword arguments...}, 'key': cache key}. One process renders a whole
batch; a job whose cache files exist is skipped. Each job writes CACHE/<key>.npy (H, W, 4 float32,
linear, row 0 at the top) and CACHE/<key>.json (timings and notes)."""

import json
import math
import os
import sys
import time

import bmesh
import bpy
import numpy as np
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CACHE = os.environ.get('LUCENT_FID_CACHE', os.path.join(HERE, 'cache'))
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import engine_calls  # noqa: E402  (bake_kw, read_ply)
sys.path.insert(0, os.path.join(ROOT, 'addon'))  # materials.py and units.py are bpy-free
import materials  # noqa: E402
import units  # noqa: E402
import volume_texture  # noqa: E402  (bpy and numpy only: no other add-on module)


def _import_native():
    build = os.environ.get('LUCENT_BUILD', os.path.join(ROOT, 'build', 'fid'))
    if not os.path.isabs(build):
        build = os.path.join(ROOT, build)
    for d in (os.path.join(build, 'native'), build):
        if any(f.startswith('lucent_native') for f in (os.listdir(d) if os.path.isdir(d) else [])):
            sys.path.insert(0, d)
            break
    import lucent_native
    return lucent_native


def _read_ply(path):
    return engine_calls.read_ply(path)


# ---------------------------------------------------------------------------------------------
# Geometry

def _box(bm, size, cuts, split_x):
    bmesh.ops.create_cube(bm, size=1.0)
    for v in bm.verts:
        v.co = Vector((v.co.x * size[0], v.co.y * size[1], v.co.z * size[2]))
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=cuts, use_grid_fill=True)
    if split_x:
        for f in bm.faces:
            f.material_index = 0 if f.calc_center_median().x < 0 else 1


def _shell(bm, radius, thickness, cap_deg, rings=24, segments=64):
    """Spherical cap of half-angle cap_deg around +z, outer radius `radius`, closed by a rim."""
    cap = math.radians(cap_deg)
    layers = []
    for r in (radius, radius - thickness):
        rows = [[bm.verts.new((0.0, 0.0, r))]]
        for i in range(1, rings + 1):
            th = cap * i / rings
            rows.append([bm.verts.new((r * math.sin(th) * math.cos(2 * math.pi * j / segments),
                                       r * math.sin(th) * math.sin(2 * math.pi * j / segments),
                                       r * math.cos(th))) for j in range(segments)])
        layers.append(rows)
    for li, rows in enumerate(layers):
        flip = li == 1  # the inner surface faces the centre
        for j in range(segments):
            tri = [rows[0][0], rows[1][j], rows[1][(j + 1) % segments]]
            bm.faces.new(tri[::-1] if flip else tri)
        for i in range(1, rings):
            for j in range(segments):
                q = [rows[i][j], rows[i + 1][j], rows[i + 1][(j + 1) % segments], rows[i][(j + 1) % segments]]
                bm.faces.new(q[::-1] if flip else q)
    o, n = layers[0][rings], layers[1][rings]
    for j in range(segments):
        bm.faces.new([o[j], n[j], n[(j + 1) % segments], o[(j + 1) % segments]])
    zmid = 0.5 * (radius + (radius - thickness) * math.cos(cap))
    for v in bm.verts:
        v.co.z -= zmid
    bmesh.ops.recalc_face_normals(bm, faces=bm.faces[:])


def build_mesh(geo):
    me = bpy.data.meshes.new('fid')
    bm = bmesh.new()
    t = geo['type']
    if t == 'box':
        _box(bm, geo['size'], geo['cuts'], geo.get('split_x', False))
    elif t == 'uv_sphere':
        bmesh.ops.create_uvsphere(bm, u_segments=geo['segments'], v_segments=geo['rings'], radius=geo['radius'])
    elif t == 'shell':
        _shell(bm, geo['radius'], geo['thickness'], geo['cap_angle'])
    elif t == 'ply':
        v, f = _read_ply(geo['path'])
        v = v.astype(np.float64)
        lo, hi = v.min(0), v.max(0)
        v = (v - 0.5 * (lo + hi)) * (geo['height'] / (hi[1] - lo[1]))
        verts = [bm.verts.new(tuple(p)) for p in v]
        for tri in f:
            try:
                bm.faces.new([verts[i] for i in tri])
            except ValueError:  # a duplicate face of the decimated scan
                pass
    else:
        raise ValueError(f"unknown geometry {t}")
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    bm.to_mesh(me)
    bm.free()
    return me


# ---------------------------------------------------------------------------------------------
# Scene

def principled(mat_desc, name, eevee_translucency=True):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    p = nt.nodes['Principled BSDF']
    p.subsurface_method = 'RANDOM_WALK'
    c = tuple(mat_desc['color']) + (1.0,)
    p.inputs['Base Color'].default_value = c
    p.inputs['Subsurface Color'].default_value = c
    p.inputs['Subsurface'].default_value = 1.0
    p.inputs['Subsurface Radius'].default_value = mat_desc['radius']
    p.inputs['Subsurface IOR'].default_value = mat_desc['ior']
    p.inputs['Subsurface Anisotropy'].default_value = mat_desc['anisotropy']
    p.inputs['Specular'].default_value = 0.0
    p.inputs['Sheen'].default_value = 0.0
    p.inputs['Clearcoat'].default_value = 0.0
    m.use_sss_translucency = eevee_translucency  # EEVEE: light through thin parts
    return m


def emission_material():
    m = bpy.data.materials.new('lucent_emission')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new('ShaderNodeOutputMaterial')
    em = nt.nodes.new('ShaderNodeEmission')
    at = nt.nodes.new('ShaderNodeAttribute')
    at.attribute_name = 'lucent_radiance'
    em.inputs['Strength'].default_value = 1.0
    nt.links.new(at.outputs['Color'], em.inputs['Color'])
    nt.links.new(em.outputs['Emission'], out.inputs['Surface'])
    return m


def look_at(ob, target):
    d = Vector(target) - ob.location
    ob.rotation_euler = d.to_track_quat('-Z', 'Y').to_euler()


def build_scene(desc):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.unit_settings.scale_length = 1.0
    world = bpy.data.worlds.new('black')
    world.use_nodes = True
    world.node_tree.nodes['Background'].inputs['Strength'].default_value = 0.0
    sc.world = world
    me = build_mesh(desc['geometry'])
    ob = bpy.data.objects.new('subject', me)
    sc.collection.objects.link(ob)
    for i, md in enumerate(desc['materials']):
        me.materials.append(principled(md, f"m{i}"))
    L = desc['light']
    ld = bpy.data.lights.new('sun', 'SUN')
    ld.energy = L['strength']
    ld.angle = math.radians(0.5)
    lo = bpy.data.objects.new('sun', ld)
    sc.collection.objects.link(lo)
    d = Vector(L['direction']).normalized()
    lo.rotation_euler = d.to_track_quat('-Z', 'Y').to_euler()  # a sun shines along its local -z
    C = desc['camera']
    cd = bpy.data.cameras.new('cam')
    cd.type = C['type']
    if C['type'] == 'ORTHO':
        cd.ortho_scale = C['ortho_scale']
    else:
        cd.lens = C['lens']
    cd.clip_start, cd.clip_end = 1e-3, 100.0
    co = bpy.data.objects.new('cam', cd)
    sc.collection.objects.link(co)
    co.location = C['location']
    look_at(co, C['look_at'])
    sc.camera = co
    r = sc.render
    r.resolution_x, r.resolution_y = desc['film']
    r.resolution_percentage = 100
    r.film_transparent = True
    r.threads_mode = 'FIXED'
    r.threads = 2
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    r.image_settings.color_mode = 'RGBA'
    sc.view_settings.view_transform = 'Standard'
    sc.view_settings.look = 'None'
    bpy.context.view_layer.update()
    return sc, ob, lo


def render_pixels(sc, path):
    sc.render.filepath = path
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    dt = time.perf_counter() - t0
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    os.remove(path)
    return px.reshape(h, w, 4)[::-1].copy(), dt  # row 0 at the top


def setup_cycles(sc, samples):
    sc.render.engine = 'CYCLES'
    cy = sc.cycles
    cy.device = 'CPU'
    cy.samples = samples
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.seed = 0
    cy.max_bounces = 4
    cy.diffuse_bounces = 4
    cy.glossy_bounces = 0
    cy.transmission_bounces = 0
    cy.caustics_reflective = False
    cy.caustics_refractive = False


def setup_eevee(sc, samples):
    sc.render.engine = 'BLENDER_EEVEE'
    ee = sc.eevee
    ee.taa_render_samples = samples
    ee.use_soft_shadows = True
    ee.shadow_cascade_size = '2048'
    ee.sss_samples = 7
    ee.sss_jitter_threshold = 0.3


def lucent_inputs(ob, lo, desc):
    """The bake's inputs: world-space vertices (V,3) float32, triangles (T,3) int32, material index
    per triangle, media dicts (the add-on's Cycles conversion) and the light dict."""
    me = ob.data
    n = len(me.vertices)
    co = np.empty(n * 3, np.float32)
    me.vertices.foreach_get('co', co)
    co = co.reshape(n, 3)
    tris = np.empty(len(me.polygons) * 3, np.int32)
    me.polygons.foreach_get('vertices', tris)
    tris = tris.reshape(-1, 3)
    mi = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get('material_index', mi)
    media = []
    for md in desc['materials']:
        m, _ = materials.medium_from_subsurface(md['color'], md['radius'], md['anisotropy'], md['ior'],
                                                materials.RW_SKIN, (3, 4))
        media.append(m)
    L = desc['light']
    light, _ = units.light_to_engine('SUN', L['strength'], (1.0, 1.0, 1.0), [list(r) for r in lo.matrix_world])
    return co, tris, mi, media, light


def lucent_bake(ln, ob, lo, desc, bake_kw):
    """The engine's bake of the object (lucent_native.bake with the add-on's conversions)."""
    co, tris, mi, media, light = lucent_inputs(ob, lo, desc)
    return engine_calls.bake_kw(ln, co, tris, [light], media=media, triangle_media=mi if len(media) > 1 else None,
                                **dict(bake_kw))


def show_per_vertex(ob, res):
    """The radiance as the point attribute lucent_radiance, seen as Emission (strength 1)."""
    me = ob.data
    rad = np.asarray(res['radiance'], np.float32)
    if rad.shape[1] == 1:
        rad = np.repeat(rad, 3, axis=1)
    attr = me.attributes.get('lucent_radiance') or me.attributes.new('lucent_radiance', 'FLOAT_COLOR', 'POINT')
    rgba = np.concatenate([rad, np.ones((len(rad), 1), np.float32)], axis=1)
    attr.data.foreach_set('color', rgba.ravel())
    me.update()
    me.materials.clear()
    me.materials.append(emission_material())


def show_per_pixel(ln, sc, ob, res):
    """The radiance grid per pixel as the add-on shows it: padded and packed by the engine into the
    scene atlas, the object's placement properties, a material that is the 'Lucent Preview Grid'
    group alone (no shader below it), and the compositor showing the group's AOV 'lucent'."""
    volume_texture.write_grids([volume_texture.grid_entry(ob, res)], ln.pad_grid, ln.pack_slices, keep=False)
    m = bpy.data.materials.new('lucent_pixel')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new('ShaderNodeOutputMaterial')
    group = nt.nodes.new('ShaderNodeGroup')
    group.node_tree = volume_texture.preview_group()
    group.inputs['Strength'].default_value = 1.0
    nt.links.new(group.outputs['Shader'], out.inputs['Surface'])
    ob.data.materials.clear()
    ob.data.materials.append(m)
    volume_texture.ensure_aov(sc.view_layers[0])
    sc.use_nodes = True
    ct = sc.node_tree
    ct.nodes.clear()
    layers, comp = ct.nodes.new('CompositorNodeRLayers'), ct.nodes.new('CompositorNodeComposite')
    ct.links.new(layers.outputs[volume_texture.AOV], comp.inputs['Image'])
    ct.links.new(layers.outputs['Alpha'], comp.inputs['Alpha'])


def run_job(job, ln_holder):
    key = job['key']
    out_npy = os.path.join(CACHE, key + '.npy')
    out_json = os.path.join(CACHE, key + '.json')
    if os.path.exists(out_npy) and os.path.exists(out_json):
        return
    desc = job['scene']
    sc, ob, lo = build_scene(desc)
    info = {'scene': desc['name'], 'renderer': job['renderer'], 'samples': job['samples'],
            'blender': bpy.app.version_string}
    tmp = os.path.join(CACHE, key + '.tmp.exr')
    if job['renderer'] == 'cycles':
        setup_cycles(sc, job['samples'])
    elif job['renderer'] == 'eevee':
        setup_eevee(sc, job['samples'])
    elif job['renderer'] == 'dump':  # the bake inputs, for timing.py (no render)
        co, tris, mi, media, light = lucent_inputs(ob, lo, desc)
        np.savez(out_npy[:-4] + '.npz', vertices=co, triangles=tris, triangle_media=mi)
        np.save(out_npy, np.zeros((1, 1, 4), np.float32))
        with open(out_json, 'w') as f:
            json.dump(dict(info, media=media, light=light), f)
        return
    elif job['renderer'] in ('lucent', 'lucent_pixel'):
        if 'ln' not in ln_holder:
            ln_holder['ln'] = _import_native()
        ln = ln_holder['ln']
        pixel = job['renderer'] == 'lucent_pixel'
        res = lucent_bake(ln, ob, lo, desc, dict(job['bake'], return_volume=True) if pixel else job['bake'])
        info['bake'] = job['bake']
        info['times'] = dict(res['times'])
        if pixel:
            show_per_pixel(ln, sc, ob, res)
        else:
            show_per_vertex(ob, res)
        setup_cycles(sc, job['samples'])
        sc.cycles.max_bounces = 0  # emission seen directly: no lighting needed
    else:
        raise ValueError(job['renderer'])
    px, dt = render_pixels(sc, tmp)
    info['render_s'] = dt
    np.save(out_npy, px)
    with open(out_json, 'w') as f:
        json.dump(info, f, indent=1)
    print(f"[fid] {key} {desc['name']} {job['renderer']} {job['samples']}: {dt:.2f} s", flush=True)


def main():
    argv = sys.argv[sys.argv.index('--') + 1:] if '--' in sys.argv else []
    with open(argv[0]) as f:
        jobs = json.load(f)
    os.makedirs(CACHE, exist_ok=True)
    holder = {}
    for job in jobs:
        run_job(job, holder)


if __name__ == '__main__':
    main()
