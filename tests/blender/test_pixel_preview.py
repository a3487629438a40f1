"""Issue 10's pixel tests: real bakes shown per pixel through the radiance-grid texture and compared
in rendered images (never in attribute arrays)."""

import math
import os
import tempfile

import bmesh
import numpy as np
import pytest
from _grid_reference import pack
from _grid_reference import pad as pad_reference

bpy = pytest.importorskip("bpy")

RES = 64
_RESULTS = {}


def _native_or_reference():
    """(pad, pack): the engine's bound functions when the module has them, else the references."""
    from lucent import bridge
    ln = bridge.native()
    if hasattr(ln, 'pad_grid') and hasattr(ln, 'pack_slices'):
        return (lambda v, m: ln.pad_grid(v, m)), (lambda v: ln.pack_slices(v))
    return pad_reference, pack


def _bake_texture(scene, objects):
    """Bakes each object with the radiance volume and writes the frame's grids as the preview."""
    from lucent import bridge, gather
    from lucent import volume_texture as vt
    dg = bpy.context.evaluated_depsgraph_get()
    lights, _ = gather.scene_lights(scene, dg)
    entries = []
    for ob in objects:
        settings = gather.bake_settings(scene, ob)
        job = gather.gather_object(ob, scene, dg, lights=lights, settings=settings)
        res = bridge.bake(job, settings, return_volume=True)
        entries.append(vt.grid_entry(ob, res))
        _RESULTS[ob.name] = res
    pad, pk = _native_or_reference()
    vt.write_grids(entries, pad, pk, unit_scale=gather.unit_scale(scene))
    return entries


def _use_vertex_preview(ob):
    """The per-vertex attribute path, for contrast: the same bake's point radiance as emission."""
    from lucent import writeback
    t = ob.active_material.node_tree
    if 'Lucent Grid' in t.nodes:
        t.nodes.remove(t.nodes['Lucent Grid'])
    t.links.new(t.nodes['Principled BSDF'].outputs['BSDF'], t.nodes['Material Output'].inputs['Surface'])
    writeback.write_radiance(ob.data, _RESULTS[ob.name]['radiance'])
    writeback.preview_enable(ob)


def _use_texture_preview(ob):
    """Black, non-scattering surface + the grid group as its only light."""
    from lucent import volume_texture as vt
    m = ob.active_material
    t = m.node_tree
    p = t.nodes['Principled BSDF']
    p.inputs['Subsurface'].default_value = 0.0
    p.inputs['Specular'].default_value = 0.0
    p.inputs['Base Color'].default_value = (0, 0, 0, 1)
    if 'Lucent Grid' not in t.nodes:
        node = t.nodes.new('ShaderNodeGroup')
        node.name = 'Lucent Grid'
        node.node_tree = vt.preview_group()
        out = t.nodes['Material Output']
        t.links.new(p.outputs['BSDF'], node.inputs['Shader'])
        t.links.new(node.outputs['Shader'], out.inputs['Surface'])


def _render(scene, engine, name):
    w = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    w.use_nodes = False
    w.color = (0, 0, 0)
    scene.world = w
    for o in scene.objects:
        if o.type == 'LIGHT':
            o.hide_render = True  # only the emission is seen
    scene.render.engine = engine
    scene.render.resolution_x = scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    if engine == 'CYCLES':
        scene.cycles.samples = 8
        scene.cycles.use_denoising = False
        scene.cycles.device = 'CPU'
    else:
        scene.eevee.taa_render_samples = 4
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_pixel_'), name + '.exr')
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float32).reshape(RES, RES, 4)[..., :3]
    bpy.data.images.remove(img)
    for o in scene.objects:
        if o.type == 'LIGHT':
            o.hide_render = False
    return px


def _candle(scene, cuts):
    from conftest import translucent_material
    bpy.ops.mesh.primitive_cylinder_add(vertices=32, radius=0.02, depth=0.1)
    ob = bpy.context.active_object
    if cuts:
        bm = bmesh.new()
        bm.from_mesh(ob.data)
        vertical = [e for e in bm.edges if abs(e.verts[0].co.z - e.verts[1].co.z) > 0.05]
        bmesh.ops.subdivide_edges(bm, edges=vertical, cuts=cuts, use_grid_fill=False)
        bm.to_mesh(ob.data)
        bm.free()
    ob.data.materials.append(translucent_material('wax', radius=(0.04, 0.03, 0.02)))
    ob.lucent.enabled = True
    return ob


def _point_light(scene, location, energy):
    ld = bpy.data.lights.new('point', 'POINT')
    ld.energy = energy
    ld.shadow_soft_size = 0.0
    lo = bpy.data.objects.new('point', ld)
    scene.collection.objects.link(lo)
    lo.location = location
    return lo


def _side_camera(scene, scale):
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = scale
    cam.location = (0.0, -1.0, 0.0)
    cam.rotation_euler = (math.radians(90), 0, 0)  # looks along +y; image x = world x, image y = world z
    scene.camera = cam


def _rel_l1_lit(a, b):
    """Mean |a - b| over the pixels lit in either image, relative to b's mean there."""
    la, lb = a.max(-1), b.max(-1)
    lit = (la > 0.01 * la.max()) | (lb > 0.01 * lb.max())
    return float(np.abs(a - b)[lit].mean() / max(b[lit].mean(), 1e-12)), int(lit.sum())


@pytest.mark.parametrize('engine', ['CYCLES', 'BLENDER_EEVEE'])
def test_candle_does_not_depend_on_its_loop_cuts(scene, engine):
    """A primitive cylinder (vertices only at its rims) lit by a point light above renders within
    10 % (mean over lit pixels) of the same cylinder with 24 loop cuts."""
    from conftest import need_engine
    need_engine()
    scene.lucent.preset = 'DRAFT'
    _point_light(scene, (0.0, 0.0, 0.09), 2.0)
    _side_camera(scene, 0.14)
    images, vertex = {}, {}
    for cuts in (0, 24):
        ob = _candle(scene, cuts)
        _bake_texture(scene, [ob])
        _use_texture_preview(ob)
        images[cuts] = _render(scene, engine, f'candle{cuts}')
        _use_vertex_preview(ob)
        vertex[cuts] = _render(scene, engine, f'candle{cuts}_vertex')
        bpy.data.objects.remove(ob)
    rel, lit = _rel_l1_lit(images[0], images[24])
    rel_vertex, _ = _rel_l1_lit(vertex[0], vertex[24])
    top, bottom = images[24][40:50, 28:36].mean(), images[24][14:24, 28:36].mean()
    print(f'RESULT {engine} candle rel-L1 (0 vs 24 loop cuts) per pixel {rel:.4f} over {lit} lit px, '
          f'per vertex {rel_vertex:.4f}; top {top:.4g} bottom {bottom:.4g}')
    assert lit > 300  # the candle covers about 18 x 46 pixels
    assert top > 2.0 * bottom  # lit from above: the light falls off down the candle
    assert rel < 0.10
    # The comparison can tell meshes apart: the per-vertex path, which sees only the rims, does not pass it.
    assert rel_vertex > 0.10
