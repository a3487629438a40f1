"""The scene's world as an equirectangular radiance map (issue 14), for environment.world_lights.

Whatever the world's node tree is (a plain colour, an Environment Texture behind a Mapping node,
a Sky Texture, mixes of them), Cycles itself evaluates it: a temporary scene that holds only the
world and a panoramic equirectangular camera at the origin renders it. Each pixel is the average
of CAPTURE_SAMPLES rays spread over its area (a box filter one pixel wide), so a light smaller than a
pixel keeps its energy: a Nishita sun (0.545 degrees, about 1/30 of a 128 x 64 pixel, and 80 % of the
sky's irradiance) is either missed or counted 30 times by a ray through the pixel centre alone
(docs/fidelity_world.md measures both). With the camera turned by
(90, 0, -90) degrees the panorama's pixel (u, v) sees exactly the direction of the world's own
equirectangular mapping (environment.py), which tests/blender/test_world.py checks pixel for pixel.

A capture takes a few hundred milliseconds, so it is cached by the world's signature (its node tree,
its colour and the map size): the live preview captures again only after the world is edited, for
example when the HDRI's Mapping rotation changes. A world without nodes is a constant colour and
needs no render.
"""

import math
import os
import tempfile

import bpy
import numpy as np

from . import environment, signatures

_CACHE_SIZE = 4
_cache = {}  # signature -> (H, W, 3) float32 radiance
stats = {'renders': 0}

CAMERA_ROTATION = (math.radians(90.0), 0.0, math.radians(-90.0))
# Rays per pixel of the capture. Cycles evaluates a background alone at about 10 M rays/s here, so a
# 128 x 64 map at 1024 costs 0.6-0.8 s; the Nishita sun's energy then comes within 4 % of a 2048 x 1024
# map's (measured at four sun positions), where 256 rays were 16 % off and 64 rays 20 %.
CAPTURE_SAMPLES = 1024


def clear_cache():
    _cache.clear()


def world_signature(world, width, height, samples=None):
    if world is None:
        return None
    tree = world.node_tree if world.use_nodes else None
    return signatures.digest('world', world.name, list(world.color), width, height, samples,
                             signatures.tree_signature(tree))


def _constant(world, width, height):
    """The map of a world without nodes (its colour), or None when the world has nodes."""
    if world is None:
        return np.zeros((height, width, 3), np.float32)
    if not world.use_nodes or world.node_tree is None:
        return np.broadcast_to(np.asarray(world.color, np.float32)[:3], (height, width, 3)).copy()
    return None


def _render(world, width, height, samples=CAPTURE_SAMPLES):
    """Renders the world alone through a panoramic equirectangular camera; (H, W, 3) float32. samples = 1:
    the ray through each pixel's centre only (exactly environment.pixel_directions, for tests)."""
    scene = bpy.data.scenes.new('lucent_world_capture')
    cam_data = bpy.data.cameras.new('lucent_world_capture')
    cam = bpy.data.objects.new('lucent_world_capture', cam_data)
    folder = tempfile.mkdtemp(prefix='lucent_world_')
    path = os.path.join(folder, 'world.exr')
    image = None
    try:
        scene.world = world
        scene.collection.objects.link(cam)
        scene.camera = cam
        cam.rotation_euler = CAMERA_ROTATION
        cam_data.type = 'PANO'
        if hasattr(cam_data, 'panorama_type'):  # Blender 4.x moved it from Cycles' settings
            cam_data.panorama_type = 'EQUIRECTANGULAR'
        else:
            cam_data.cycles.panorama_type = 'EQUIRECTANGULAR'
        r = scene.render
        r.engine = 'CYCLES'
        r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
        r.film_transparent = False
        r.image_settings.file_format = 'OPEN_EXR'
        r.image_settings.color_depth = '32'
        r.filepath = path
        scene.view_settings.view_transform = 'Standard'
        scene.view_settings.look = 'None'
        scene.view_settings.exposure = 0.0
        scene.view_settings.gamma = 1.0
        c = scene.cycles
        c.device = 'CPU'
        c.samples = samples
        c.use_adaptive_sampling = False
        c.seed = 0                  # the same map for the same world: the preview does not flicker
        c.use_denoising = False
        c.pixel_filter_type = 'BOX'
        # The average over the pixel's area (its radiance times solid angle), or its centre's ray.
        c.filter_width = 1.0 if samples > 1 else 0.01
        bpy.ops.render.render(write_still=True, scene=scene.name)
        stats['renders'] += 1
        image = bpy.data.images.load(path, check_existing=False)
        px = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(px)
        return px.reshape(height, width, 4)[..., :3].copy()
    finally:
        if image is not None:
            bpy.data.images.remove(image)
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
        bpy.data.scenes.remove(scene)
        try:
            os.remove(path)
            os.rmdir(folder)
        except OSError:
            pass


def capture(world, width=128, height=64, samples=CAPTURE_SAMPLES):
    """(H, W, 3) float32 linear radiance of the world, rows from the bottom (environment.py's order)."""
    key = world_signature(world, width, height, samples)
    hit = _cache.get(key)
    if hit is not None:
        return hit
    img = _constant(world, width, height)
    if img is None:
        img = _render(world, width, height, samples)
    if len(_cache) >= _CACHE_SIZE:
        _cache.pop(next(iter(_cache)))
    _cache[key] = img
    return img


def lights(world, count, width=128, height=64):
    """(engine SUN light dicts, notes): the world as `count` suns (environment.world_lights)."""
    if world is None:
        return [], []
    out = environment.world_lights(capture(world, width, height), count, name=f"world '{world.name}'")
    if not out:
        return [], [f"world '{world.name}' is black: it adds no light"]
    return out, []
