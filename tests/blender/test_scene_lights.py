"""Lights beyond lamps (issue 14): the world as suns and emissive meshes as area lights, in the frame
pipeline. They are used when switched on, and by themselves when no lamp lights the objects. A
world-lit object is lit on the side the HDRI's sun faces, rotating the environment moves the lit
side, a black world adds nothing, and an emissive plane lights a translucent object with no lamp in
the scene."""

import math

import bpy
import numpy as np
import pytest
from conftest import add_sphere, translucent_material


@pytest.fixture
def world_scene(scene):
    from lucent import world as world_capture
    world_capture.clear_cache()
    w = bpy.data.worlds.new('lucent_test_world')
    prev = scene.world
    scene.world = w
    yield scene
    scene.lucent.use_world = False
    scene.world = prev
    bpy.data.worlds.remove(w)
    for im in [im for im in bpy.data.images if im.name.startswith('lucent_test_')]:
        bpy.data.images.remove(im)


def sun_hdri(world, rotation_z=0.0):
    """An equirectangular map with one bright disc towards +X on a faint sky, behind a Mapping node."""
    from lucent import environment
    w, h = 64, 32
    img = bpy.data.images.new('lucent_test_hdri', w, h, float_buffer=True)
    d = environment.pixel_directions(h, w)
    px = np.full((h, w, 4), 0.01, np.float32)
    px[..., 3] = 1.0
    px[d @ np.array([1.0, 0.0, 0.0]) > math.cos(0.3), :3] = 100.0
    img.pixels.foreach_set(px.ravel())
    world.use_nodes = True
    nt = world.node_tree
    env = nt.nodes.new('ShaderNodeTexEnvironment')
    env.image = img
    tc = nt.nodes.new('ShaderNodeTexCoord')
    mp = nt.nodes.new('ShaderNodeMapping')
    mp.inputs['Rotation'].default_value = (0.0, 0.0, rotation_z)
    nt.links.new(tc.outputs['Generated'], mp.inputs['Vector'])
    nt.links.new(mp.outputs['Vector'], env.inputs['Vector'])
    nt.links.new(env.outputs['Color'], nt.nodes['Background'].inputs['Color'])
    return mp


def bake_sides(scene, ob):
    from lucent import pipeline, writeback
    fr = pipeline.bake_frame(scene, bpy.context.evaluated_depsgraph_get())
    assert fr.status.get(ob.name) == 'baked', fr.messages
    L = writeback.read_radiance(ob).sum(1)
    x = np.array([v.co.x for v in ob.data.vertices])
    return L[x > 0.5 * x.max()].mean(), L[x < 0.5 * x.min()].mean()


def test_world_light_comes_from_the_hdri_sun_and_follows_its_rotation(world_scene):
    scene = world_scene
    ob = add_sphere(radius=0.05, material=translucent_material())
    ob.lucent.enabled = True
    scene.lucent.use_world = True
    scene.lucent.world_lights = 8
    mp = sun_hdri(scene.world)
    plus_x, minus_x = bake_sides(scene, ob)
    assert plus_x > 5 * minus_x  # the sun towards +X lights the +X side
    mp.inputs['Rotation'].default_value = (0.0, 0.0, math.pi)
    plus_x2, minus_x2 = bake_sides(scene, ob)
    assert minus_x2 > 5 * plus_x2  # turned half round: now the -X side


def test_with_no_lamp_the_world_lights_the_objects_by_itself(world_scene):
    """An artist's HDRI-only scene, Scene > Lucent untouched (World Light off): the world lights the
    object, with a note. Add a lamp and the world is left out again (its suns cost shadow maps)."""
    from conftest import add_sun
    from lucent import gather
    scene = world_scene
    assert not scene.lucent.use_world
    ob = add_sphere(radius=0.05, material=translucent_material())
    ob.lucent.enabled = True
    scene.lucent.world_lights = 8
    sun_hdri(scene.world)
    lights, notes = gather.scene_lights(scene, bpy.context.evaluated_depsgraph_get())
    assert len(lights) == 8 and all(li['type'] == 'SUN' for li in lights)
    assert any('the world lights them' in n for n in notes)
    plus_x, minus_x = bake_sides(scene, ob)
    assert plus_x > 5 * minus_x
    add_sun()
    lights, notes = gather.scene_lights(scene, bpy.context.evaluated_depsgraph_get())
    assert len(lights) == 1 and not any('the world lights them' in n for n in notes)


def test_black_world_gives_no_light(world_scene):
    from lucent import gather
    scene = world_scene
    scene.world.use_nodes = False
    scene.world.color = (0.0, 0.0, 0.0)
    scene.lucent.use_world = True
    lights, notes = gather.scene_lights(scene, bpy.context.evaluated_depsgraph_get())
    assert lights == [] and any('black' in n for n in notes)


def test_an_emissive_plane_lights_a_translucent_object(scene):
    from lucent import gather
    ob = add_sphere(radius=0.05, material=translucent_material())
    ob.lucent.enabled = True
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=4, y_subdivisions=4, size=0.2, location=(0.15, 0.0, 0.0),
                                    rotation=(0.0, -math.pi / 2, 0.0))
    plane = bpy.context.active_object  # 3 x 3 quads facing -X, towards the sphere
    m = bpy.data.materials.new('glow')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.remove(nt.nodes['Principled BSDF'])
    em = nt.nodes.new('ShaderNodeEmission')
    em.inputs['Strength'].default_value = 50.0
    nt.links.new(em.outputs['Emission'], nt.nodes['Material Output'].inputs['Surface'])
    plane.data.materials.append(m)
    scene.world = None
    dg = bpy.context.evaluated_depsgraph_get()
    scene.lucent.use_world = False
    scene.lucent.use_emitters = False
    # No lamp lights the sphere, so the plane does with its switch off, with a note saying so.
    lights, notes = gather.scene_lights(scene, dg)
    assert len(lights) == scene.lucent.emitter_lights and any('emissive meshes light them' in n for n in notes)
    scene.lucent.use_emitters = True
    scene.lucent.emitter_lights = 4
    lights, _ = gather.scene_lights(scene, dg)
    assert len(lights) == 4 and all(li['type'] == 'AREA' for li in lights)
    assert sum(li['strength'] for li in lights) == pytest.approx(50.0 * 0.2 * 0.2, rel=1e-4)  # L A
    plus_x, minus_x = bake_sides(scene, ob)
    scene.lucent.use_emitters = False
    assert plus_x > 5 * minus_x
