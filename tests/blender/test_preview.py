"""writeback.py: the point attribute and the 'Lucent Preview' node group, inserted and removed
without changing anything else; EEVEE and Cycles render the attribute as emission."""

import os
import tempfile

import bpy
import numpy as np
import pytest

from conftest import translucent_material


def _links(tree):
    return sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                  for l in tree.links)


def _mesh_digest(me):
    """The user's mesh (counts and every attribute's values), hashed: write_radiance must leave it
    as it was."""
    import hashlib
    h = hashlib.sha1(f"{len(me.vertices)} {len(me.edges)} {len(me.polygons)} {len(me.loops)}".encode())
    for a in sorted(me.attributes, key=lambda a: a.name):
        key = {'FLOAT_COLOR': 'color', 'BYTE_COLOR': 'color', 'FLOAT_VECTOR': 'vector', 'FLOAT2': 'vector'}.get(
            a.data_type, 'value')
        values = [tuple(getattr(d, key)) if key != 'value' else getattr(d, key) for d in a.data]
        h.update(f"{a.name}:{a.domain}:{a.data_type}:{values!r}".encode())
    return h.hexdigest()


def test_write_radiance_on_the_evaluated_geometry(scene):
    from lucent import vertex_proxy, writeback
    bpy.ops.mesh.primitive_cube_add()
    ob = bpy.context.active_object
    sub = ob.modifiers.new('sub', 'SUBSURF')
    sub.levels = 1
    me = ob.data
    before = _mesh_digest(me)
    n = len(writeback.evaluated_positions(ob))
    assert n == 26 and len(me.vertices) == 8
    vals = np.arange(n * 3, dtype=np.float32).reshape(n, 3) / 100.0
    writeback.write_radiance(ob, vals)
    assert 'lucent_radiance' not in me.attributes and _mesh_digest(me) == before
    assert ob.modifiers[-1].name == vertex_proxy.MODIFIER
    assert np.array_equal(writeback.read_radiance(ob), vals)
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg).to_mesh()
    a = ev.attributes['lucent_radiance']
    assert (a.domain, a.data_type) == ('POINT', 'FLOAT_COLOR')
    got = np.empty(n * 4, np.float32)
    a.data.foreach_get('color', got)
    ob.evaluated_get(dg).to_mesh_clear()
    assert np.allclose(got.reshape(n, 4)[:, :3], vals)  # copied by index, in order
    # wrong sizes (the original vertex count) and non-finite values are refused, old values kept
    with pytest.raises(writeback.WritebackError):
        writeback.write_radiance(ob, np.zeros((8, 3)))
    bad = vals.copy()
    bad[0, 0] = np.nan
    with pytest.raises(writeback.WritebackError):
        writeback.write_radiance(ob, bad)
    assert np.array_equal(writeback.read_radiance(ob), vals)
    # a modifier added after ours is moved above it at the next write
    ob.modifiers.new('bevel', 'BEVEL')
    writeback.write_radiance(ob, np.ones((len(writeback.evaluated_positions(ob)), 3)))
    assert ob.modifiers[-1].name == vertex_proxy.MODIFIER
    writeback.remove_radiance(ob)
    assert vertex_proxy.MODIFIER not in ob.modifiers and _mesh_digest(me) == before
    assert not [o for o in bpy.data.objects if o.name.startswith(vertex_proxy.PROXY_PREFIX)]


def test_preview_toggle_restores_links(scene):
    from lucent import writeback
    bpy.ops.mesh.primitive_cube_add()
    ob = bpy.context.active_object
    m = translucent_material('wax')
    ob.data.materials.append(m)
    before_links = _links(m.node_tree)
    before_nodes = sorted(n.name for n in m.node_tree.nodes)
    assert writeback.preview_enable(ob, strength=2.0)
    node = m.node_tree.nodes[writeback.NODE_NAME]
    assert node.node_tree.name == writeback.GROUP and node.inputs['Strength'].default_value == 2.0
    # The material's own output is untouched (Cycles renders it); Lucent's output targets EEVEE.
    out = m.node_tree.nodes['Material Output']
    assert out.target == 'ALL' and out.inputs['Surface'].links[0].from_node.name == 'Principled BSDF'
    lucent_out = m.node_tree.nodes['Lucent Output']
    assert lucent_out.target == 'EEVEE' and lucent_out.inputs['Surface'].links[0].from_node == node
    assert node.inputs['Shader'].links[0].from_node.name == 'Principled BSDF'
    assert not writeback.preview_enable(ob)  # idempotent
    assert len([n for n in m.node_tree.nodes if n.bl_idname == 'ShaderNodeGroup']) == 1
    assert writeback.preview_disable(ob)
    assert _links(m.node_tree) == before_links
    assert sorted(n.name for n in m.node_tree.nodes) == before_nodes
    writeback.remove_preview_group()
    assert writeback.GROUP not in bpy.data.node_groups
    assert not writeback.preview_disable(ob)


def test_preview_on_unlinked_output_and_no_material(scene):
    from lucent import writeback
    bpy.ops.mesh.primitive_cube_add()
    ob = bpy.context.active_object
    m = bpy.data.materials.new('bare')
    m.use_nodes = True
    out = m.node_tree.nodes['Material Output']
    for l in list(out.inputs['Surface'].links):
        m.node_tree.links.remove(l)
    ob.data.materials.append(m)
    writeback.preview_enable(ob)
    assert m.node_tree.nodes['Lucent Output'].inputs['Surface'].is_linked and not out.inputs['Surface'].is_linked
    writeback.preview_disable(ob)
    assert not out.inputs['Surface'].is_linked and writeback.NODE_NAME not in m.node_tree.nodes
    assert 'Lucent Output' not in m.node_tree.nodes
    # No material at all: one is added for the preview, and removed again.
    bpy.ops.mesh.primitive_cube_add(location=(3, 0, 0))
    ob2 = bpy.context.active_object
    n_mats = len(bpy.data.materials)
    writeback.preview_enable(ob2)
    assert len(ob2.material_slots) == 1 and len(bpy.data.materials) == n_mats + 1
    writeback.preview_disable(ob2)
    assert len(ob2.material_slots) == 0 and len(bpy.data.materials) == n_mats
    assert 'lucent_added_material' not in ob2


def test_live_preview_toggle_inserts_and_removes(scene):
    bpy.ops.mesh.primitive_cube_add()
    ob = bpy.context.active_object
    m = translucent_material('wax')
    ob.data.materials.append(m)
    before = _links(m.node_tree)
    ob.lucent["enabled"] = True  # raw: without the checkbox's own preview
    for lock in (False, True):
        scene.render.use_lock_interface = lock
        scene.lucent.live_preview = True
        assert scene.render.use_lock_interface
        assert 'Lucent Preview' in m.node_tree.nodes
        scene.lucent.live_preview = False
        assert 'Lucent Preview' not in m.node_tree.nodes and _links(m.node_tree) == before
        assert scene.render.use_lock_interface == lock  # as it was before Live Preview


def _emission_scene(scene, engine):
    """A plane facing an orthographic camera, black Principled, attribute = (0.5, 0.25, 1.0) on the
    right half's vertices and 0 on the left."""
    from lucent import writeback
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=4, y_subdivisions=4, size=2.0)
    ob = bpy.context.active_object
    m = bpy.data.materials.new('black')
    m.use_nodes = True
    p = m.node_tree.nodes['Principled BSDF']
    p.inputs['Base Color'].default_value = (0, 0, 0, 1)
    p.inputs['Specular'].default_value = 0.0
    ob.data.materials.append(m)
    co = np.empty(len(ob.data.vertices) * 3, np.float32)
    ob.data.vertices.foreach_get('co', co)
    x = co.reshape(-1, 3)[:, 0]
    vals = np.zeros((len(x), 3), np.float32)
    vals[x > 0.01] = (0.5, 0.25, 1.0)
    writeback.write_radiance(ob, vals)
    scene.lucent.cycles = engine == 'CYCLES'  # this test is about the emission, in either engine
    writeback.preview_enable(ob, strength=1.0)
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = 2.0
    cam.location = (0, 0, 3)
    scene.camera = cam
    w = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    w.use_nodes = False
    w.color = (0, 0, 0)
    scene.world = w
    scene.render.engine = engine
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    if engine == 'CYCLES':
        scene.cycles.samples = 4
        scene.cycles.use_denoising = False
        scene.cycles.device = 'CPU'
    else:
        scene.eevee.taa_render_samples = 1
    return ob


@pytest.mark.parametrize('engine', ['BLENDER_EEVEE', 'CYCLES'])
def test_preview_renders_attribute_as_emission(scene, engine):
    _emission_scene(scene, engine)
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_preview_'), 'p.exr')
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float32).reshape(16, 16, 4)[..., :3]
    bpy.data.images.remove(img)
    # away from the interpolated middle column of faces and from the image border (pixel filter)
    right, left = px[2:-2, 12:-2], px[2:-2, 2:4]
    print(f'RESULT {engine} right {right.reshape(-1, 3).mean(0)} left {left.reshape(-1, 3).mean(0)}')
    assert np.allclose(right.reshape(-1, 3).mean(0), (0.5, 0.25, 1.0), atol=0.02)
    assert left.max() < 0.02


def test_baked_sphere_preview_lit_side_is_bright(scene):
    """A real bake shown through the preview group: in a Cycles render (emission only) the half of
    the sphere facing the sun is brighter than the far half."""
    import math
    from conftest import add_sphere, add_sun
    m = translucent_material('wax')
    p = m.node_tree.nodes['Principled BSDF']
    p.inputs['Base Color'].default_value = (0, 0, 0, 1)
    ob = add_sphere(radius=0.05, segments=24, rings=12)
    ob.data.materials.append(m)
    ob.lucent.enabled = True
    # Bake with the translucent material, then make its surface black (no subsurface, no specular)
    # so that the render shows the preview's emission alone.
    add_sun(energy=10.0, rotation=(math.radians(90), 0, 0))  # light travels +y: the -y side is lit
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    p.inputs['Subsurface'].default_value = 0.0
    p.inputs['Specular'].default_value = 0.0
    from lucent import writeback
    scene.lucent.cycles = True  # rendered in Cycles: Lucent's emission alone
    writeback.preview_enable(ob)
    for o in list(scene.objects):
        if o.type == 'LIGHT':
            o.hide_render = True  # only the emission is seen
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = 0.12
    cam.location = (0.5, 0.0, 0.0)
    cam.rotation_euler = (math.radians(90), 0.0, math.radians(90))  # looks along -x; image x = +y
    scene.camera = cam
    w = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    w.use_nodes = False
    w.color = (0, 0, 0)
    scene.world = w
    scene.render.engine = 'CYCLES'
    scene.cycles.samples = 4
    scene.cycles.use_denoising = False
    scene.cycles.device = 'CPU'
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_preview_'), 'sphere.exr')
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float32).reshape(16, 16, 4)[..., :3].max(-1)
    bpy.data.images.remove(img)
    lit, far = px[4:12, 2:6].mean(), px[4:12, 10:14].mean()  # image left = -y (lit), right = +y
    print(f'RESULT baked preview lit {lit:.4g} far {far:.4g}')
    assert lit > 1e-3 and lit > 2.0 * far
