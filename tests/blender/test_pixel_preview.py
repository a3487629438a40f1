"""Issue 10's pixel tests: scenes baked through the add-on (Bake Frame, Bake Sequence) with the
surface per pixel, shown through the radiance-grid texture and compared in rendered images
(never in attribute arrays)."""

import math
import os
import subprocess
import tempfile

import bmesh
import numpy as np
import pytest
import _grid_reference as reference
from test_preview import _mesh_digest

bpy = pytest.importorskip("bpy")

RES = 64


@pytest.fixture
def pixel(scene, monkeypatch):
    """The scene with the surface per pixel. Where the engine module does not have the texture
    functions yet, the numpy references of their documented contracts stand in for them."""
    from lucent import bridge
    if not all(hasattr(bridge.native(), f) for f in ('pad_grid', 'pack_slices', 'write_exr_half')):
        monkeypatch.setattr(bridge, 'has_grid_texture', lambda: True)
        monkeypatch.setattr(bridge, 'pad_grid', lambda v, m, rings=1: reference.pad(v, m, rings))
        monkeypatch.setattr(bridge, 'pack_slices', reference.pack)
        monkeypatch.setattr(bridge, 'write_exr_half', _blender_exr)
    scene.lucent.surface = 'PIXEL'
    scene.lucent.preset = 'DRAFT'
    return scene


def _blender_exr(path, rgba):
    img = bpy.data.images.new('exr', rgba.shape[1], rgba.shape[0], float_buffer=True, is_data=True)
    img.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    img.filepath_raw = path
    img.file_format = 'OPEN_EXR'
    img.use_half_precision = True
    img.save()
    bpy.data.images.remove(img)


def _black_and_preview(ob, surface='PIXEL'):
    """Bake first, then this: a black, non-scattering surface + the preview as its only light."""
    from lucent import writeback
    for slot in ob.material_slots:
        p = slot.material.node_tree.nodes['Principled BSDF']
        p.inputs['Subsurface'].default_value = 0.0
        p.inputs['Specular'].default_value = 0.0
        p.inputs['Base Color'].default_value = (0, 0, 0, 1)
    writeback.preview_enable(ob, 1.0, surface)


def _restore_wax(ob):
    for slot in ob.material_slots:
        slot.material.node_tree.nodes['Principled BSDF'].inputs['Subsurface'].default_value = 1.0


def _setup_render(scene, engine):
    scene.lucent.cycles = engine == 'CYCLES'  # these tests look at Lucent's emission in either engine
    w = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    w.use_nodes = False
    w.color = (0, 0, 0)
    scene.world = w
    scene.render.engine = engine
    scene.render.resolution_x = scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    scene.cycles.samples = 8
    scene.cycles.use_denoising = False
    scene.cycles.device = 'CPU'
    scene.eevee.taa_render_samples = 4


def _read(path):
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float32).reshape(img.size[1], img.size[0], 4)[..., :3]
    bpy.data.images.remove(img)
    return px


def _render(scene, engine, name):
    _setup_render(scene, engine)
    lights = [o for o in scene.objects if o.type == 'LIGHT']
    for o in lights:
        o.hide_render = True  # only the emission is seen
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_pixel_'), name + '.exr')
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    for o in lights:
        o.hide_render = False
    return _read(path)


def _bake(ob):
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}, ob.lucent.last_message


def _wax(radius=(0.04, 0.03, 0.02)):
    from conftest import translucent_material
    return translucent_material('wax', radius=radius)


def _point_light(scene, location, energy):
    ld = bpy.data.lights.new('point', 'POINT')
    ld.energy = energy
    ld.shadow_soft_size = 0.0
    lo = bpy.data.objects.new('point', ld)
    scene.collection.objects.link(lo)
    lo.location = location
    return lo


def _keyed_point_light(scene, frames):
    """A point light beside the origin whose energy is keyed to the frame number at frames."""
    light = _point_light(scene, (0.0, -0.08, 0.03), 1.0)
    for f in frames:
        light.data.energy = float(f)
        light.data.keyframe_insert('energy', frame=f)
    return light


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


def _candle(cuts):
    bpy.ops.mesh.primitive_cylinder_add(vertices=32, radius=0.02, depth=0.1)
    ob = bpy.context.active_object
    if cuts:
        bm = bmesh.new()
        bm.from_mesh(ob.data)
        vertical = [e for e in bm.edges if abs(e.verts[0].co.z - e.verts[1].co.z) > 0.05]
        bmesh.ops.subdivide_edges(bm, edges=vertical, cuts=cuts, use_grid_fill=False)
        bm.to_mesh(ob.data)
        bm.free()
    ob.data.materials.append(_wax())
    ob.lucent.enabled = True
    return ob


@pytest.mark.parametrize('engine', ['CYCLES', 'BLENDER_EEVEE'])
def test_candle_does_not_depend_on_its_loop_cuts(pixel, engine):
    """A primitive cylinder (vertices only at its rims) lit by a point light above renders within
    10 % (mean over lit pixels) of the same cylinder with 24 loop cuts."""
    scene = pixel
    _point_light(scene, (0.0, 0.0, 0.09), 2.0)
    _side_camera(scene, 0.14)
    images, vertex = {}, {}
    for cuts in (0, 24):
        ob = _candle(cuts)
        scene.lucent.surface = 'PIXEL'
        _bake(ob)
        _black_and_preview(ob, 'PIXEL')
        images[cuts] = _render(scene, engine, f'candle{cuts}')
        # The per-vertex path on the same scene, for contrast.
        _restore_wax(ob)
        scene.lucent.surface = 'VERTEX'
        _bake(ob)
        _black_and_preview(ob, 'VERTEX')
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


def _split_edges_modifier(ob):
    """A Geometry Nodes modifier that splits every edge: each face becomes a piece of its own."""
    g = bpy.data.node_groups.new('split', 'GeometryNodeTree')
    g.inputs.new('NodeSocketGeometry', 'Geometry')
    g.outputs.new('NodeSocketGeometry', 'Geometry')
    gi, go = g.nodes.new('NodeGroupInput'), g.nodes.new('NodeGroupOutput')
    split = g.nodes.new('GeometryNodeSplitEdges')
    g.links.new(gi.outputs[0], split.inputs['Mesh'])
    g.links.new(split.outputs['Mesh'], go.inputs[0])
    mod = ob.modifiers.new('split', 'NODES')
    mod.node_group = g
    return mod


def _sphere(name, location=(0.0, 0.0, 0.0)):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.04, location=location, segments=24, ring_count=12)
    ob = bpy.context.active_object
    ob.name = name
    ob.data.materials.append(_wax())
    ob.lucent.enabled = True
    return ob


def _baked_message(surface):
    """What Bake Frame writes into Object.lucent.last_message per surface."""
    return 'grid' if surface == 'PIXEL' else 'points'


@pytest.mark.parametrize('surface', ['PIXEL', 'VERTEX'])
def test_topology_per_frame_shows_light_on_every_frame(pixel, surface):
    """A Remesh modifier with an animated voxel size and a Geometry Nodes split both show light on
    every frame (Cycles), and it is the light of the same shape baked without modifiers (the frame's
    evaluated mesh as a plain object). Per vertex too: the attribute is written on the evaluated
    geometry, and the user's mesh stays as it was."""
    scene = pixel
    scene.lucent.surface = surface
    ld = bpy.data.lights.new('sun', 'SUN')
    ld.energy = 5.0
    sun = bpy.data.objects.new('sun', ld)
    scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(-60), 0, 0)  # light travels +y and down: the camera side is lit
    _side_camera(scene, 0.1)
    ob = _sphere('remeshed')
    remesh = ob.modifiers.new('remesh', 'REMESH')
    remesh.mode = 'VOXEL'
    for f, size in ((1, 0.004), (3, 0.008)):
        remesh.voxel_size = size
        remesh.keyframe_insert('voxel_size', frame=f)
    split = _split_edges_modifier(ob)
    mesh_before = _mesh_digest(ob.data)
    counts = []
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        split.show_render = split.show_viewport = frame != 2  # frame 2: Remesh alone
        dg = bpy.context.evaluated_depsgraph_get()
        ob_eval = ob.evaluated_get(dg)
        counts.append(len(ob_eval.data.vertices))
        plain = bpy.data.objects.new('plain', bpy.data.meshes.new_from_object(ob_eval))
        scene.collection.objects.link(plain)
        plain.matrix_world = ob.matrix_world
        plain.lucent.enabled = True
        _restore_wax(ob)
        _bake(ob)  # bakes both: each object has its own grid or proxy
        done = _baked_message(surface)
        assert done in ob.lucent.last_message and done in plain.lucent.last_message, ob.lucent.last_message
        _black_and_preview(ob, surface)
        images = {}
        for shown, hidden in ((ob, plain), (plain, ob)):
            shown.hide_render, hidden.hide_render = False, True
            images[shown.name] = _render(scene, 'CYCLES', f'{shown.name}{frame}')
        ob.hide_render = False
        px, ref = images[ob.name], images['plain']
        rel, lit = _rel_l1_lit(px, ref)
        print(f'RESULT topology {surface} frame {frame}: {counts[-1]} evaluated vertices, mean {px.mean():.4g} '
              f'(modifiers applied {ref.mean():.4g}), rel-L1 {rel:.4f} over {lit} px')
        assert lit > 300 and px.mean() > 1e-3
        assert rel < 0.10
        bpy.data.objects.remove(plain)
    assert len(set(counts)) == 3 and len(ob.data.vertices) not in counts  # the topology really changed
    assert _mesh_digest(ob.data) == mesh_before  # nothing was written into the user's mesh


@pytest.mark.parametrize('surface', ['PIXEL', 'VERTEX'])
def test_linked_duplicates_lit_differently_look_different(pixel, surface):
    """Two linked duplicates (one mesh, one material), a point light behind one of them: each shows
    its own light (EEVEE), per pixel (placement properties) and per vertex (a proxy each)."""
    scene = pixel
    scene.lucent.surface = surface
    a = _sphere('A', (-0.06, 0.0, 0.0))
    b = bpy.data.objects.new('B', a.data)
    scene.collection.objects.link(b)
    b.location = (0.06, 0.0, 0.0)
    b.lucent.enabled = True
    assert b.data == a.data and b.active_material == a.active_material
    ld = bpy.data.lights.new('spot', 'SPOT')
    ld.energy = 5.0
    ld.spot_size = math.radians(30)
    ld.shadow_soft_size = 0.0
    spot = bpy.data.objects.new('spot', ld)
    scene.collection.objects.link(spot)
    spot.location = (-0.06, 0.15, 0.0)  # behind A, seen through it by the camera at -y; B is outside the cone
    spot.rotation_euler = (math.radians(-90), 0, 0)  # shines along -y
    _side_camera(scene, 0.24)
    _bake(a)
    done = _baked_message(surface)
    assert done in a.lucent.last_message and done in b.lucent.last_message
    _black_and_preview(a, surface)
    px = _render(scene, 'BLENDER_EEVEE', 'duplicates')
    left, right = px[24:40, 10:28].mean(), px[24:40, 36:54].mean()
    print(f'RESULT duplicates {surface} A (lit from behind) {left:.4g}, B {right:.4g}')
    assert left > 1e-3 and left > 3.0 * right


_PLAYER = """
import bpy, sys
assert 'lucent' not in bpy.context.preferences.addons, 'the add-on must not be enabled here'
sc = bpy.context.scene
sc.frame_set(int(sys.argv[-2]))
for o in sc.objects:
    if o.type == 'LIGHT':
        o.hide_render = True
sc.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
"""


def test_sequence_plays_without_the_addon(pixel):
    """A sequence baked with Lucent (light energy keyed 1 -> 6 over frames 1-6), saved, opened in a
    Blender without the add-on and rendered at frame 6 shows frame 6's light: 6 times frame 1's."""
    from lucent import sequence
    scene = pixel
    ob = _sphere('seq')
    light = _keyed_point_light(scene, (1, 6))
    for fc in light.data.animation_data.action.fcurves:
        for kp in fc.keyframe_points:
            kp.interpolation = 'LINEAR'
    _side_camera(scene, 0.1)
    _setup_render(scene, 'CYCLES')
    scene.frame_start, scene.frame_end = 1, 6
    tmp = tempfile.mkdtemp(prefix='lucent_pseq_')
    job = sequence.SequenceJob(bpy.context, range(1, 7), cache_root=os.path.join(tmp, 'cache')).prepare()
    job.run()
    assert all(os.path.isfile(job.grid_file(f)) for f in range(1, 7)), os.listdir(os.path.join(tmp, 'cache'))
    # The black material makes the cache stale: inside Blender the add-on hides a stale frame
    # (test_cache_panel.py); the file saved holds the sequence, which is what a render node plays.
    _black_and_preview(ob)
    scene.frame_set(1)
    blend = os.path.join(tmp, 'seq.blend')
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    player = os.path.join(tmp, 'player.py')
    with open(player, 'w') as fh:
        fh.write(_PLAYER)
    env = dict(os.environ)
    env.pop('DISPLAY', None)
    env['EGL_PLATFORM'] = 'surfaceless'
    frames = {}
    for f in (1, 6):
        out = os.path.join(tmp, f'frame{f}.exr')
        r = subprocess.run([bpy.app.binary_path, '--factory-startup', '-b', blend, '-noaudio', '--python-exit-code',
                            '1', '--python', player, '--', str(f), out], env=env, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
        frames[f] = _read(out)
    frame1, frame6 = frames[1], frames[6]
    lit = frame1.max(-1) > 0.02 * frame1.max()
    ratio = float(frame6[lit].mean() / frame1[lit].mean())
    print(f'RESULT sequence without the add-on: frame 6 / frame 1 = {ratio:.4f} over {int(lit.sum())} px')
    assert lit.sum() > 100
    assert abs(ratio - 6.0) < 0.3


def test_live_preview_swaps_the_texture_per_frame(pixel):
    """With the live preview on, each frame change rebakes and swaps the in-memory atlas: a sun
    keyed 2 -> 8 shows 4 times the light, and the object's grid placement is set."""
    from lucent import volume_texture as vt
    scene = pixel
    ob = _sphere('live')
    ld = bpy.data.lights.new('sun', 'SUN')
    sun = bpy.data.objects.new('sun', ld)
    scene.collection.objects.link(sun)
    for f, e in ((1, 2.0), (2, 8.0)):
        ld.energy = e
        ld.keyframe_insert('energy', frame=f)
    scene.lucent.debounce = 0.0
    scene.frame_set(1)
    scene.lucent.live_preview = True
    try:
        bpy.context.evaluated_depsgraph_get()
        assert ob.active_material.node_tree.nodes['Lucent Preview'].node_tree.name == vt.GROUP
        maxima = {}
        for f in (1, 2):
            scene.frame_set(f)
            img = bpy.data.images[vt.IMAGE]
            px = np.array(img.pixels[:], np.float32)
            maxima[f] = float(px.reshape(-1, 4)[:, :3].max())
            assert ob[vt.PROP_VOXEL] > 0, ob.lucent.last_message
        print(f'RESULT live preview atlas max frame 1 {maxima[1]:.4g}, frame 2 {maxima[2]:.4g}')
        assert maxima[1] > 0 and abs(maxima[2] / maxima[1] - 4.0) < 0.05
        assert any(aov.name == vt.AOV for aov in scene.view_layers[0].aovs)
    finally:
        scene.lucent.live_preview = False
