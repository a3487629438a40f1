"""The world captured as an equirectangular radiance map (addon/world.py) and turned into suns
(addon/environment.py): Cycles' own evaluation of the world, pixel for pixel against the map's
convention, the Mapping rotation, constant and black worlds, and the capture cache."""

import math

import bpy
import numpy as np
import pytest


@pytest.fixture
def world(scene):
    w = bpy.data.worlds.new('lucent_test_world')
    prev = scene.world
    scene.world = w
    yield w
    scene.world = prev
    bpy.data.worlds.remove(w)
    for im in [im for im in bpy.data.images if im.name.startswith('lucent_test_')]:
        bpy.data.images.remove(im)


def uv_image(width, height):
    """An image whose red channel is u and green channel v at every pixel centre."""
    img = bpy.data.images.new('lucent_test_uv', width, height, float_buffer=True)
    px = np.zeros((height, width, 4), np.float32)
    px[..., 0] = ((np.arange(width) + 0.5) / width)[None, :]
    px[..., 1] = ((np.arange(height) + 0.5) / height)[:, None]
    px[..., 3] = 1.0
    img.pixels.foreach_set(px.ravel())
    return img, px[..., :3]


def environment_world(world, image, rotation_z=None, strength=1.0):
    world.use_nodes = True
    nt = world.node_tree
    bg = nt.nodes['Background']
    bg.inputs['Strength'].default_value = strength
    env = nt.nodes.new('ShaderNodeTexEnvironment')
    env.image = image
    env.interpolation = 'Closest'
    nt.links.new(env.outputs['Color'], bg.inputs['Color'])
    if rotation_z is not None:
        tc = nt.nodes.new('ShaderNodeTexCoord')
        mp = nt.nodes.new('ShaderNodeMapping')
        mp.inputs['Rotation'].default_value = (0.0, 0.0, rotation_z)
        nt.links.new(tc.outputs['Generated'], mp.inputs['Vector'])
        nt.links.new(mp.outputs['Vector'], env.inputs['Vector'])
    return env


def test_capture_matches_the_equirectangular_convention(lucent, world):
    from lucent import world as world_capture
    world_capture.clear_cache()
    img, expected = uv_image(64, 32)
    environment_world(world, img)
    # One ray through each pixel centre: the direction convention exactly (the default capture
    # averages each pixel's area, which blends texels at the pixel's edges).
    got = world_capture.capture(world, 64, 32, samples=1)
    assert got.shape == (32, 64, 3)
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_capture_is_cached_until_the_world_changes(lucent, world):
    from lucent import world as world_capture
    world_capture.clear_cache()
    img, _ = uv_image(32, 16)
    environment_world(world, img, strength=2.0)
    before = world_capture.stats['renders']
    a = world_capture.capture(world, 32, 16)
    b = world_capture.capture(world, 32, 16)
    assert world_capture.stats['renders'] == before + 1 and b is a
    world.node_tree.nodes['Background'].inputs['Strength'].default_value = 3.0
    c = world_capture.capture(world, 32, 16)
    assert world_capture.stats['renders'] == before + 2
    np.testing.assert_allclose(c, a * 1.5, rtol=1e-5)


def test_mapping_rotation_moves_the_sun(lucent, world):
    from lucent import environment, world as world_capture
    world_capture.clear_cache()
    w, h = 64, 32
    img = bpy.data.images.new('lucent_test_disc', w, h, float_buffer=True)
    d = environment.pixel_directions(h, w)
    px = np.full((h, w, 4), 0.02, np.float32)
    px[..., 3] = 1.0
    px[d @ np.array([1.0, 0.0, 0.0]) > math.cos(0.25), :3] = 200.0  # a sun towards +X
    img.pixels.foreach_set(px.ravel())
    env = environment_world(world, img, rotation_z=0.0)
    env.interpolation = 'Linear'
    a = environment.world_lights(world_capture.capture(world, w, h), 8)[0]
    world.node_tree.nodes['Mapping'].inputs['Rotation'].default_value = (0.0, 0.0, math.radians(90.0))
    b = environment.world_lights(world_capture.capture(world, w, h), 8)[0]
    ta, tb = -np.array(a['direction']), -np.array(b['direction'])
    assert ta[0] > 0.9
    # The Mapping node turns the lookup vector; the sun then comes from +Y or -Y, not +X.
    assert abs(tb[1]) > 0.9 and abs(tb[0]) < 0.3


def test_constant_and_black_worlds_need_no_render(lucent, world):
    from lucent import environment, world as world_capture
    world_capture.clear_cache()
    world.use_nodes = False
    world.color = (0.2, 0.3, 0.4)
    before = world_capture.stats['renders']
    m = world_capture.capture(world, 16, 8)
    assert world_capture.stats['renders'] == before
    np.testing.assert_allclose(m, np.broadcast_to((0.2, 0.3, 0.4), m.shape), rtol=1e-6)
    total = sum(np.array(li['color']) * li['strength'] for li in environment.world_lights(m, 8))
    np.testing.assert_allclose(total, 4 * math.pi * np.array([0.2, 0.3, 0.4]), rtol=1e-5)
    world.color = (0.0, 0.0, 0.0)
    assert environment.world_lights(world_capture.capture(world, 16, 8), 8) == []


def test_a_constant_node_world_conserves_irradiance_through_the_capture(lucent, world):
    # A Background of colour C and strength 2 through Cycles' capture (the node path, not the shortcut
    # for worlds without nodes): the suns carry 4 pi (2 C) within 2 %, the integral over the sphere.
    from lucent import world as world_capture
    world_capture.clear_cache()
    world.use_nodes = True
    bg = world.node_tree.nodes['Background']
    bg.inputs['Color'].default_value = (0.2, 0.5, 0.8, 1.0)
    bg.inputs['Strength'].default_value = 2.0
    lights, notes = world_capture.lights(world, 32)
    assert len(lights) == 32 and not notes
    total = sum(np.array(li['color']) * li['strength'] for li in lights)
    np.testing.assert_allclose(total, 4 * math.pi * 2.0 * np.array([0.2, 0.5, 0.8]), rtol=0.02)


def test_a_sun_smaller_than_a_capture_pixel_keeps_its_energy(lucent, world):
    # A disc of 0.6 degrees radius (a seventh of a 128 x 64 capture pixel) in a 1024 x 512 map: the
    # capture averages each pixel's area, so the world's integral comes within 5 % of the map's own;
    # a ray through each pixel centre alone would miss the disc or count it seven times over.
    from lucent import environment, world as world_capture
    world_capture.clear_cache()
    w, h = 1024, 512
    img = bpy.data.images.new('lucent_test_small_sun', w, h, float_buffer=True)
    d = environment.pixel_directions(h, w)
    t = np.array([0.3, -0.5, 0.6]) / np.linalg.norm([0.3, -0.5, 0.6])
    px = np.full((h, w, 4), 0.05, np.float32)
    px[..., 3] = 1.0
    px[d @ t > math.cos(math.radians(0.6)), :3] = 2.0e4
    img.pixels.foreach_set(px.ravel())
    environment_world(world, img)  # Closest: the map is constant over each of its pixels
    want = environment.total_irradiance(px[..., :3])
    assert want[0] > 5 * 4 * math.pi * 0.05  # the disc dominates the sky's integral
    got = environment.total_irradiance(world_capture.capture(world, 128, 64))
    np.testing.assert_allclose(got, want, rtol=0.05)
