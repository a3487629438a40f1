"""Light units against Cycles: a white diffuse plane under each light type renders E/pi in Cycles
(Lambert), so pi * pixel is the irradiance Cycles delivers. units.py's conversion, evaluated with
the engine's light model (units.irradiance), must predict it per pixel. Then the engine's own RSM
must deliver the same irradiance (total flux on a face = integral of E over it).
Numbers: docs/blender_units.md."""

import math
import os
import tempfile

import bpy
import numpy as np
import pytest

RES = 8           # pixels per side
VIEW = 0.2        # orthographic view width, scene units
HEIGHT = 2.0      # light height above the plane


def _cycles_plane(scene):
    bpy.ops.mesh.primitive_plane_add(size=40.0)
    plane = bpy.context.active_object
    m = bpy.data.materials.new('white')
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new('ShaderNodeOutputMaterial')
    dif = nt.nodes.new('ShaderNodeBsdfDiffuse')
    dif.inputs['Color'].default_value = (1, 1, 1, 1)
    nt.links.new(dif.outputs[0], out.inputs['Surface'])
    plane.data.materials.append(m)
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = VIEW
    scene.camera = cam
    world = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    world.use_nodes = False
    world.color = (0, 0, 0)
    scene.world = world
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    scene.view_settings.exposure = 0.0
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    return cam


def _render(scene, path):
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float64).reshape(RES, RES, 4)
    bpy.data.images.remove(img)
    return px[..., 0]


def _add_light(scene, kind, setup):
    ld = bpy.data.lights.new(kind, kind)
    ob = bpy.data.objects.new(kind, ld)
    scene.collection.objects.link(ob)
    ob.location = (0.0, 0.0, HEIGHT)
    ld.energy = 100.0
    if kind == 'SUN':
        ld.angle = 0.0
    else:
        ld.shadow_soft_size = 0.0
    setup(ld, ob)
    return ob


CASES = {
    'sun': ('SUN', 0.0, lambda ld, ob: setattr(ob, 'rotation_euler', (0.4, 0.0, 0.0))),
    'point': ('POINT', 0.5, lambda ld, ob: None),
    'spot_axis': ('SPOT', 0.0, lambda ld, ob: (setattr(ld, 'spot_size', math.radians(90)),
                                               setattr(ld, 'spot_blend', 0.0))),
    'spot_edge': ('SPOT', 1.5, lambda ld, ob: (setattr(ld, 'spot_size', math.radians(90)),
                                               setattr(ld, 'spot_blend', 0.5))),
    'area_rect': ('AREA', 0.5, lambda ld, ob: (setattr(ld, 'shape', 'RECTANGLE'), setattr(ld, 'size', 1.0),
                                                setattr(ld, 'size_y', 0.5),
                                                setattr(ob, 'rotation_euler', (0.5, 0.2, 0.0)),
                                                setattr(ob, 'scale', (2.0, 1.0, 1.0)))),
    'area_disk': ('AREA', 0.5, lambda ld, ob: (setattr(ld, 'shape', 'DISK'), setattr(ld, 'size', 1.5))),
}


def _engine_light(scene, ob):
    from lucent import gather
    lights, _ = gather.scene_lights(scene, bpy.context.evaluated_depsgraph_get())
    (light,) = [l for l in lights if l['name'] == ob.name]
    if light['type'] == 'AREA':
        light['area_samples'] = 64  # the prediction's own quadrature, not the engine default
    return light


def _predict(light, camx, scale):
    from lucent import units
    e = np.zeros((RES, RES))
    for j in range(RES):
        for i in range(RES):
            p = ((camx + ((i + 0.5) / RES - 0.5) * VIEW) * scale, (((j + 0.5) / RES - 0.5) * VIEW) * scale, 0.0)
            e[j, i] = units.irradiance(light, p, (0.0, 0.0, 1.0))[0]
    return e


def test_cycles_irradiance_matches_conversion(scene):
    """One Cycles render per case (8x8 px, 16 samples: ~0.3 s each on 2 cores)."""
    cam = _cycles_plane(scene)
    tmp = tempfile.mkdtemp(prefix='lucent_units_')
    ratios = {}
    for name, (kind, camx, setup) in CASES.items():
        ob = _add_light(scene, kind, setup)
        cam.location = (camx, 0.0, 5.0)
        bpy.context.view_layer.update()
        cycles = math.pi * _render(scene, os.path.join(tmp, name + '.exr'))
        pred = _predict(_engine_light(scene, ob), camx, 1.0)
        ratios[name] = float(cycles.mean() / pred.mean())
        # per pixel too: the falloff across the view must match, not only the mean
        # (area lights are sampled stochastically by Cycles: 16 samples leave ~1-2% noise per pixel)
        rtol = 0.03 if kind == 'AREA' else 0.01
        assert np.allclose(cycles, pred, rtol=rtol), (name, cycles[0, :3], pred[0, :3])
        bpy.data.objects.remove(ob)
    print('RESULT cycles/predicted', {k: round(v, 4) for k, v in ratios.items()})
    tol = {'area_disk': 0.01}  # the disk is approximated by a rectangle of equal area
    for name, r in ratios.items():
        assert abs(r - 1.0) < tol.get(name, 0.005), (name, r)


def test_unit_scale_changes_nothing_in_cycles_and_nothing_predicted(scene):
    cam = _cycles_plane(scene)
    tmp = tempfile.mkdtemp(prefix='lucent_units_')
    ob = _add_light(scene, 'POINT', lambda ld, o: None)
    cam.location = (0.5, 0.0, 5.0)
    bpy.context.view_layer.update()
    a = _render(scene, os.path.join(tmp, 'm.exr'))
    scene.unit_settings.scale_length = 0.01
    b = _render(scene, os.path.join(tmp, 'cm.exr'))
    assert np.allclose(a, b, rtol=1e-4)  # Cycles ignores the unit scale
    pred = _predict(_engine_light(scene, ob), 0.5, 0.01)  # engine: metres, intensity * s^2
    assert np.allclose(math.pi * b, pred, rtol=0.02)


# ---------------------------------------------------------------------------------------------
# The engine's RSM against the same prediction.

@pytest.mark.parametrize('kind', ['SUN', 'POINT', 'SPOT', 'AREA'])
def test_engine_rsm_flux_matches_prediction(scene, kind):
    from lucent import bridge, units
    m = bridge.native()
    # A closed 1 x 1 x 0.1 box; the light 2 above its top face.
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    box = bpy.context.active_object
    box.scale = (1.0, 1.0, 0.1)
    setup = {'SUN': lambda ld, ob: None, 'POINT': lambda ld, ob: None,
             'SPOT': lambda ld, ob: (setattr(ld, 'spot_size', math.radians(120)), setattr(ld, 'spot_blend', 0.3)),
             'AREA': lambda ld, ob: setattr(ld, 'size', 0.8)}[kind]
    ob = _add_light(scene, kind, setup)
    from lucent import gather
    job = gather.gather_object(box, scene, bpy.context.evaluated_depsgraph_get())
    light = [l for l in job.lights if l['name'] == ob.name][0]
    voxel = 1.0 / 32
    origin = (-0.5 - 2 * voxel, -0.5 - 2 * voxel, -0.05 - 2 * voxel)
    dims = (36, 36, int(round(0.1 / voxel)) + 4)
    r = m.render_rsm(job.vertices, job.triangles, light, origin, voxel, dims, 4)
    top = (r['normal'][:, 2] > 0.99) & (r['position'][:, 2] > 0.04)
    flux = float(r['flux'][top, 0].sum())
    # integral of the predicted irradiance over the top face (64 x 64 midpoint rule)
    n = 64
    xs = (np.arange(n) + 0.5) / n - 0.5
    light_pred = dict(light)
    if kind == 'AREA':
        light_pred['area_samples'] = light.get('area_samples', 4)  # same quadrature as the engine
    e = sum(units.irradiance(light_pred, (x, y, 0.05), (0, 0, 1), spot_cosine=(kind == 'SPOT'))[0]
            for x in xs for y in xs)
    predicted = e / (n * n)  # face area 1
    print(f'RESULT rsm {kind} flux {flux:.5g} predicted {predicted:.5g} ratio {flux / predicted:.4f}')
    assert flux == pytest.approx(predicted, rel=0.01)
