"""gather.py: evaluated meshes in world space and metres, animation and deformation, winding under
negative scale, topology-changing modifiers, materials per face, lights, shared meshes."""

import math

import bpy
import numpy as np
import pytest

from conftest import add_sphere, add_sun, translucent_material


def _signed_volume(v, t):
    a, b, c = v[t[:, 0]].astype(np.float64), v[t[:, 1]].astype(np.float64), v[t[:, 2]].astype(np.float64)
    return float(np.einsum('ij,ij->i', a, np.cross(b, c)).sum() / 6.0)


def _gather(ob):
    from lucent import gather
    sc = bpy.context.scene
    return gather.gather_object(ob, sc, bpy.context.evaluated_depsgraph_get(),
                                settings=gather.bake_settings(sc, ob))


def test_world_space_dtypes_and_units(scene):
    from lucent import gather
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(1.0, 2.0, 3.0))
    ob = bpy.context.active_object
    ob.rotation_euler = (0.3, 0.2, 0.1)
    add_sun()
    job = _gather(ob)
    v, t = job.vertices, job.triangles
    assert v.dtype == np.float32 and t.dtype == np.int32 and v.flags.c_contiguous and t.flags.c_contiguous
    assert v.shape == (8, 3) and t.shape == (12, 3)
    assert np.allclose(v.mean(0), (1, 2, 3), atol=1e-5)
    assert math.isclose(_signed_volume(v, t), 8.0, rel_tol=1e-5)  # outward winding
    assert job.points is v and job.num_points == 8
    # Scene in centimetres: the engine gets metres.
    scene.unit_settings.scale_length = 0.01
    job2 = _gather(ob)
    assert np.allclose(job2.vertices, v * 0.01, atol=1e-7)
    assert job2.hash != job.hash
    assert math.isclose(gather.unit_scale(scene), 0.01, rel_tol=1e-6)


def test_negative_scale_keeps_outward_winding(scene):
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    ob = bpy.context.active_object
    add_sun()
    ob.scale = (1.0, -2.0, 1.0)
    job = _gather(ob)
    # the evaluated matrix is used (the original's is stale until evaluation) and the winding fixed
    assert math.isclose(_signed_volume(job.vertices, job.triangles), 16.0, rel_tol=1e-5)


def test_shape_key_animation_follows_frame(scene):
    ob = add_sphere(radius=1.0)
    add_sun()
    ob.shape_key_add(name='Basis')
    k = ob.shape_key_add(name='Grow')
    co = np.empty(len(ob.data.vertices) * 3, np.float32)
    ob.data.vertices.foreach_get('co', co)
    k.data.foreach_set('co', co * 2.0)
    k.value = 0.0
    k.keyframe_insert('value', frame=1)
    k.value = 1.0
    k.keyframe_insert('value', frame=11)
    scene.frame_set(1)
    r1 = np.linalg.norm(_gather(ob).vertices, axis=1).max()
    scene.frame_set(11)
    j11 = _gather(ob)
    r11 = np.linalg.norm(j11.vertices, axis=1).max()
    scene.frame_set(6)
    r6 = np.linalg.norm(_gather(ob).vertices, axis=1).max()
    assert math.isclose(r1, 1.0, rel_tol=1e-4) and math.isclose(r11, 2.0, rel_tol=1e-4)
    assert 1.2 < r6 < 1.8  # interpolated (Bezier), strictly between


def test_armature_deformation(scene):
    bpy.ops.mesh.primitive_cylinder_add(radius=0.1, depth=2.0, vertices=12, end_fill_type='NGON')
    ob = bpy.context.active_object
    add_sun()
    arm = bpy.data.armatures.new('arm')
    rig = bpy.data.objects.new('rig', arm)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='EDIT')
    b = arm.edit_bones.new('b')
    b.head, b.tail = (0, 0, -1), (0, 0, 1)
    bpy.ops.object.mode_set(mode='OBJECT')
    mod = ob.modifiers.new('arm', 'ARMATURE')
    mod.object = rig
    vg = ob.vertex_groups.new(name='b')
    vg.add(list(range(len(ob.data.vertices))), 1.0, 'REPLACE')
    base = _gather(ob).vertices.copy()
    pb = rig.pose.bones['b']
    pb.location = (0.0, 0.5, 0.0)  # bone-local Y is world +Z for this bone
    job = _gather(ob)
    d = job.vertices - base
    assert np.allclose(d, (0.0, 0.0, 0.5), atol=1e-5), d[:3]
    assert job.points is job.vertices


def test_topology_changing_modifier_bakes_evaluated_vertices(scene):
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    ob = bpy.context.active_object
    add_sun()
    wave = ob.modifiers.new('disp', 'DISPLACE')
    wave.strength = 0.5
    sub = ob.modifiers.new('sub', 'SUBSURF')
    sub.levels = 2
    job = _gather(ob)
    # Nothing is sampled at the original 8 vertices: the points are the evaluated mesh's.
    dg = bpy.context.evaluated_depsgraph_get()
    assert len(job.vertices) == len(ob.evaluated_get(dg).data.vertices) > 8
    assert job.points is job.vertices and job.num_points == len(job.vertices)


def test_mirror_modifier_geometry_and_points(scene):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(1.0, 0.0, 0.0))
    ob = bpy.context.active_object
    bpy.ops.object.transform_apply(location=True)
    add_sun()
    ob.modifiers.new('mir', 'MIRROR')
    job = _gather(ob)
    assert len(job.points) == len(job.vertices) == 16
    assert job.vertices[:, 0].min() < -1.0  # the mirrored half is in the voxelized geometry


def test_materials_per_face(scene):
    from lucent import materials
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    ob = bpy.context.active_object
    add_sun()
    ob.data.materials.append(translucent_material('a', radius=(0.1, 0.1, 0.1)))
    ob.data.materials.append(translucent_material('b', radius=(0.01, 0.01, 0.01)))
    mi = np.zeros(len(ob.data.polygons), np.int32)
    mi[:2] = 1
    ob.data.polygons.foreach_set('material_index', mi)
    job = _gather(ob)
    assert len(job.media) == 2
    assert job.triangle_media.dtype == np.int32 and job.triangle_media.shape == (12,)
    assert (job.triangle_media == 1).sum() == 4
    sa, sb = job.media[0]['sigma_t'][0], job.media[1]['sigma_t'][0]
    assert math.isclose(sb / sa, 10.0, rel_tol=1e-3)
    # the same conversion as calling materials.py on the node's values (3.4, Random Walk default)
    expect, _ = materials.medium_from_node('PRINCIPLED', {'Subsurface': 1.0, 'Subsurface Radius': (0.1,) * 3,
                                                          'Subsurface Color': (0.8, 0.8, 0.8, 1.0),
                                                          'Base Color': (0.8, 0.8, 0.8, 1.0), 'Subsurface IOR': 1.4},
                                           'RANDOM_WALK', (3, 4))
    assert np.allclose(job.media[0]['sigma_t'], expect['sigma_t'], rtol=1e-5)
    # a single material: no triangle_media
    ob.data.materials.pop(index=1)
    ob.data.polygons.foreach_set('material_index', np.zeros(len(ob.data.polygons), np.int32))
    assert _gather(ob).triangle_media is None


def test_material_through_mix_shader_and_no_material(scene):
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    ob = bpy.context.active_object
    add_sun()
    job = _gather(ob)
    assert len(job.media) == 1 and any('no material' in n for n in job.notes)
    m = translucent_material('mix', radius=(0.1, 0.1, 0.1))
    nt = m.node_tree
    out = nt.nodes['Material Output']
    p = nt.nodes['Principled BSDF']
    mix = nt.nodes.new('ShaderNodeMixShader')
    glossy = nt.nodes.new('ShaderNodeBsdfGlossy')
    nt.links.new(glossy.outputs[0], mix.inputs[1])
    nt.links.new(p.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs['Surface'])
    ob.data.materials.append(m)
    job = _gather(ob)
    assert job.media[0]['sigma_t'][0] < 1e3  # found the Principled behind the Mix Shader


def test_lights_gathered_and_hidden_ones_skipped(scene):
    from lucent import gather
    add_sun('s1', energy=3.0, rotation=(math.radians(90), 0, 0))
    ld = bpy.data.lights.new('p', 'POINT')
    ld.energy = 40.0
    p = bpy.data.objects.new('p', ld)
    scene.collection.objects.link(p)
    p.location = (0.0, 0.0, 5.0)
    hidden = add_sun('hidden')
    hidden.hide_set(True)
    hidden.hide_render = True
    lights, notes = gather.scene_lights(scene, bpy.context.evaluated_depsgraph_get())
    assert [l['name'] for l in lights] == ['p', 's1']
    assert math.isclose(lights[0]['strength'], 40.0 / (4 * math.pi), rel_tol=1e-6)
    assert np.allclose(lights[1]['direction'], (0.0, 1.0, 0.0), atol=1e-6)  # -Z rotated 90 deg about X
    scene.unit_settings.scale_length = 0.5
    lights, _ = gather.scene_lights(scene, bpy.context.evaluated_depsgraph_get())
    assert np.allclose(lights[0]['position'], (0.0, 0.0, 2.5))
    assert math.isclose(lights[0]['strength'], 40.0 / (4 * math.pi) * 0.25, rel_tol=1e-6)


def test_linked_duplicates_bake_apart(scene):
    from lucent import pipeline
    a = add_sphere(material=translucent_material())
    b = bpy.data.objects.new('dup', a.data)
    scene.collection.objects.link(b)
    a.lucent.enabled = b.lucent.enabled = True
    add_sun()
    jobs, fr = pipeline.gather_frame(scene, bpy.context.evaluated_depsgraph_get())
    assert sorted(j.object for j in jobs) == sorted([a.name, b.name]) and not fr.errors


def test_no_lights_is_an_error(scene):
    from lucent import gather, pipeline
    a = add_sphere(material=translucent_material())
    a.lucent.enabled = True
    scene.world = None  # a world would light a lamp-less scene (test_scene_lights.py)
    with pytest.raises(gather.GatherError, match='no visible lights'):
        pipeline.gather_frame(scene, bpy.context.evaluated_depsgraph_get())
