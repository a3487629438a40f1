"""Issue 13: nothing is counted twice. With the preview on, EEVEE adds Lucent's light once to the
material (in place of its own Subsurface Translucency) and Cycles renders its own subsurface,
exactly as with the preview off, unless Lucent in Cycles is on; then Cycles adds the same light
EEVEE adds."""

import math
import os
import tempfile

import bpy
import numpy as np

from conftest import add_sphere, add_sun, translucent_material

RES = 24


def _setup(scene):
    ob = add_sphere(radius=0.05, segments=24, rings=12, material=translucent_material('wax', radius=(0.05, 0.03, 0.02)))
    ob.lucent.enabled = True
    add_sun(energy=5.0, rotation=(math.radians(60), 0.0, math.radians(30)))
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = 0.12
    cam.location = (0.0, -0.5, 0.0)
    cam.rotation_euler = (math.radians(90), 0.0, 0.0)
    scene.camera = cam
    w = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    w.use_nodes = False
    w.color = (0, 0, 0)
    scene.world = w
    r = scene.render
    r.resolution_x = r.resolution_y = RES
    r.resolution_percentage = 100
    r.filter_size = 0.0
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.cycles.device = 'CPU'
    scene.cycles.seed = 0
    scene.cycles.filter_width = 0.01
    scene.eevee.taa_render_samples = 1
    return ob


def _render(scene, engine, name):
    scene.render.engine = engine
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_level_'), name + '.exr')
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float32).reshape(RES, RES, 4)[..., :3].copy()
    bpy.data.images.remove(img)
    return px


def test_each_engine_counts_the_light_once(scene):
    from lucent import writeback
    ob = _setup(scene)
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    assert writeback.material_has_preview(ob.material_slots[0].material)  # the bake shows its result
    eevee_on, cycles_on = _render(scene, 'BLENDER_EEVEE', 'e_on'), _render(scene, 'CYCLES', 'c_on')
    scene.lucent.intensity = 2.0
    eevee_on2 = _render(scene, 'BLENDER_EEVEE', 'e_on2')
    scene.lucent.intensity = 1.0
    scene.lucent.cycles = True
    cycles_lucent = _render(scene, 'CYCLES', 'c_lucent')
    scene.lucent.cycles = False
    assert bpy.ops.lucent.preview_disable() == {'FINISHED'}
    eevee_off, cycles_off = _render(scene, 'BLENDER_EEVEE', 'e_off'), _render(scene, 'CYCLES', 'c_off')

    lucent_eevee = eevee_on - eevee_off
    lucent_cycles = cycles_lucent - cycles_off
    print(f"RESULT level: EEVEE off {eevee_off.mean():.5g} on {eevee_on.mean():.5g} (x2 {eevee_on2.mean():.5g}); "
          f"Cycles off {cycles_off.mean():.5g} on {cycles_on.mean():.5g} with Lucent {cycles_lucent.mean():.5g}; "
          f"Lucent's light EEVEE {lucent_eevee.mean():.5g} Cycles {lucent_cycles.mean():.5g}")
    # Cycles with the preview on renders what it renders with the preview off: its own subsurface.
    np.testing.assert_allclose(cycles_on, cycles_off, rtol=0, atol=1e-6)
    # EEVEE adds Lucent's light, once: twice the intensity adds it twice.
    assert lucent_eevee.mean() > 0.02 * eevee_off.mean() and lucent_eevee.min() > -1e-4
    np.testing.assert_allclose((eevee_on2 - eevee_on).mean(), lucent_eevee.mean(), rtol=0.02)
    # Lucent in Cycles adds the same light EEVEE adds (the same emission, seen directly).
    np.testing.assert_allclose(lucent_cycles.mean(), lucent_eevee.mean(), rtol=0.1)
