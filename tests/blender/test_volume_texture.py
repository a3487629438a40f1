"""The radiance grid as a texture (addon/volume_texture.py): rendered pixels against the analytic
trilinear value of a known grid, in EEVEE and Cycles; linked duplicates with their own grids; the
AOV 'lucent'; an OpenEXR sequence played by a Blender without the add-on."""

import math
import os
import subprocess
import tempfile

import numpy as np
import pytest
from _grid_reference import pack
from conftest import bare_material

bpy = pytest.importorskip("bpy")

RES = 32


def ramp_grid(dims, voxel):
    """R ramps in x, G in z, B in y (voxel coordinates): a linear field, which trilinear
    interpolation reproduces exactly inside the sample lattice."""
    i, j, k = np.meshgrid(*(np.arange(n, dtype=np.float32) for n in dims), indexing='ij')
    return np.stack([0.1 + 0.1 * i, 0.05 + 0.08 * k, 0.2 + 0.05 * j], -1).astype(np.float32)


def ramp_value(p, origin, voxel, dims):
    g = np.clip((p - origin) / voxel - 0.5, 0, np.asarray(dims) - 1)
    return np.stack([0.1 + 0.1 * g[..., 0], 0.05 + 0.08 * g[..., 2], 0.2 + 0.05 * g[..., 1]], -1)


def _camera(scene, location, rotation, ortho_scale):
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = ortho_scale
    cam.location = location
    cam.rotation_euler = rotation
    scene.camera = cam
    return cam


def _setup_render(scene, engine, res=RES):
    w = bpy.data.worlds.get('lucent_black') or bpy.data.worlds.new('lucent_black')
    w.use_nodes = False
    w.color = (0, 0, 0)
    scene.world = w
    scene.render.engine = engine
    scene.render.resolution_x = scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.filter_size = 0.0  # EEVEE: no pixel filter, so a pixel shows its centre's value
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    if engine == 'CYCLES':
        scene.cycles.samples = 4
        scene.cycles.use_denoising = False
        scene.cycles.device = 'CPU'
        scene.cycles.filter_width = 0.01
        scene.cycles.pixel_filter_type = 'BLACKMAN_HARRIS'  # set, not inherited from an earlier test
    else:
        scene.eevee.taa_render_samples = 1


def _render(scene, name):
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_vtex_'), name + '.exr')
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.array(img.pixels[:], np.float32).reshape(h, w, 4)[..., :3]
    bpy.data.images.remove(img)
    return px


def _grid_material(name, base_emission=None):
    """A material whose surface is the preview group alone (or on top of an emission shader)."""
    from lucent import volume_texture as vt
    m, out = bare_material(name)
    t = m.node_tree
    node = t.nodes.new('ShaderNodeGroup')
    node.node_tree = vt.preview_group()
    node.inputs['Strength'].default_value = 1.0
    if base_emission is not None:
        em = t.nodes.new('ShaderNodeEmission')
        em.inputs['Color'].default_value = (*base_emission, 1.0)
        t.links.new(em.outputs['Emission'], node.inputs['Shader'])
    t.links.new(node.outputs['Shader'], out.inputs['Surface'])
    return m


def _xz_plane(size, y, material):
    """A plane in the world xz plane at height y, facing -y (towards the camera)."""
    bpy.ops.mesh.primitive_plane_add(size=size, location=(0.0, y, 0.0), rotation=(math.radians(90), 0, 0))
    ob = bpy.context.active_object
    ob.data.materials.append(material)
    return ob


def _pixel_centres(res, scale):
    c = (np.arange(res) + 0.5 - res / 2) * scale / res
    return c  # world coordinate of each pixel centre along one image axis


DIMS = (6, 5, 7)
VOXEL = 0.1
ORIGIN = np.array([-0.3, -0.25, -0.35])


@pytest.mark.parametrize('engine', ['BLENDER_EEVEE', 'CYCLES'])
def test_ramp_grid_renders_its_trilinear_value(scene, engine):
    """A plane cutting a ramp grid between slice centres shows, pixel by pixel, the trilinear value
    of the grid at the pixel's world position (nearest-texel or slice-floor sampling would not)."""
    from lucent import volume_texture as vt
    atlas, layout = pack(ramp_grid(DIMS, VOXEL))
    img = vt.upload(atlas)
    m = _grid_material('grid')
    y_plane = 0.03  # g.y = 2.8: between slices' rows, fraction 0.8
    ob = _xz_plane(0.5, y_plane, m)
    vt.set_placement(ob, vt.placement(ORIGIN, VOXEL, DIMS, layout, (0, 0), (atlas.shape[1], atlas.shape[0])))
    _camera(scene, (0.0, -2.0, 0.0), (math.radians(90), 0, 0), 0.5)  # image x = world x, image y = world z
    _setup_render(scene, engine)
    px = _render(scene, 'ramp')
    c = _pixel_centres(RES, 0.5)
    xs, zs = np.meshgrid(c, c, indexing='xy')  # rows = z (bottom row first), columns = x
    p = np.stack([xs, np.full_like(xs, y_plane), zs], -1)
    want = ramp_value(p, ORIGIN, VOXEL, DIMS)
    inner = (slice(1, -1), slice(1, -1))
    err = np.abs(px[inner] - want[inner])
    print(f'RESULT {engine} ramp max|err| {err.max():.2e} mean {err.mean():.2e} image {img.size[:]}')
    assert err.max() < 2e-3
    # The field really varies across the image: a slice-floor lookup would be off by up to 0.08 in G.
    assert px[inner][..., 1].max() - px[inner][..., 1].min() > 0.3


@pytest.mark.parametrize('engine', ['BLENDER_EEVEE', 'CYCLES'])
def test_aov_holds_lucent_emission_alone(scene, engine):
    """Under an emissive base shader, the combined pass is base + grid and the AOV 'lucent' is the
    grid alone (the compositor routes the AOV to the saved image)."""
    from lucent import volume_texture as vt
    atlas, layout = pack(ramp_grid(DIMS, VOXEL))
    vt.upload(atlas)
    m = _grid_material('grid_on_red', base_emission=(0.5, 0.0, 0.0))
    ob = _xz_plane(0.5, 0.0, m)
    vt.set_placement(ob, vt.placement(ORIGIN, VOXEL, DIMS, layout, (0, 0), (atlas.shape[1], atlas.shape[0])))
    _camera(scene, (0.0, -2.0, 0.0), (math.radians(90), 0, 0), 0.5)
    _setup_render(scene, engine, res=16)
    aov = vt.ensure_aov(scene.view_layers[0])
    assert vt.ensure_aov(scene.view_layers[0]) == aov and len(scene.view_layers[0].aovs) == 1
    combined = _render(scene, 'combined')
    scene.use_nodes = True
    tree = scene.node_tree
    for n in list(tree.nodes):
        tree.nodes.remove(n)
    rl = tree.nodes.new('CompositorNodeRLayers')
    comp = tree.nodes.new('CompositorNodeComposite')
    tree.links.new(rl.outputs[vt.AOV], comp.inputs['Image'])
    lucent = _render(scene, 'aov')
    scene.use_nodes = False
    inner = (slice(2, -2), slice(2, -2))
    diff = combined[inner] - lucent[inner]
    print(f'RESULT {engine} aov combined-minus-lucent mean {diff.reshape(-1, 3).mean(0)}')
    assert np.allclose(diff, (0.5, 0.0, 0.0), atol=2e-3)
    assert lucent[inner][..., 1].min() > 0.05  # the grid is there


def _constant_grid(value, dims=(4, 4, 4)):
    return np.broadcast_to(np.asarray(value, np.float32), (*dims, 3)).copy()


@pytest.mark.parametrize('engine', ['BLENDER_EEVEE', 'CYCLES'])
def test_linked_duplicates_show_their_own_grids(scene, engine):
    """Two objects sharing one mesh and one material, each with its own block of the scene atlas,
    render their own values."""
    from lucent import volume_texture as vt
    vals = [(0.2, 0.6, 0.1), (0.9, 0.3, 0.5)]
    m = _grid_material('one material')
    a = _xz_plane(0.2, 0.0, m)
    a.location.x = -0.15
    b = bpy.data.objects.new('dup', a.data)  # linked duplicate: same mesh, same material
    scene.collection.objects.link(b)
    b.location = (0.15, 0.0, 0.0)
    b.rotation_euler = a.rotation_euler
    assert b.data == a.data and b.active_material == a.active_material
    # One frame's write-back (padding is the identity here: the grids are constant).
    entries = [{'object': ob, 'volume': _constant_grid(v), 'mask': np.ones((4, 4, 4), bool),
                'origin': np.array(ob.location) - 0.2, 'voxel_size': 0.1} for ob, v in zip((a, b), vals)]
    times = vt.write_grids(entries, pad=lambda v, mask: v, pack=pack)
    assert set(times) == {'pad_pack_ms', 'compose_ms', 'upload_ms', 'placement_ms'}
    assert a[vt.PROP_UV0][:] != b[vt.PROP_UV0][:]  # two blocks of one image
    _camera(scene, (0.0, -2.0, 0.0), (math.radians(90), 0, 0), 0.5)
    _setup_render(scene, engine)
    px = _render(scene, 'dups')
    c = _pixel_centres(RES, 0.5)
    left = px[12:20][:, (c > -0.22) & (c < -0.08)].reshape(-1, 3).mean(0)
    right = px[12:20][:, (c > 0.08) & (c < 0.22)].reshape(-1, 3).mean(0)
    print(f'RESULT {engine} duplicates left {left} right {right}')
    assert np.allclose(left, vals[0], atol=2e-3) and np.allclose(right, vals[1], atol=2e-3)


def test_pack_blocks_never_overlap():
    from lucent import volume_texture as vt
    sizes = [(66, 66), (130, 40), (10, 200), (66, 66), (1, 1)]
    offsets, (w, h) = vt.pack_blocks(sizes)
    cover = np.zeros((h, w), int)
    for (x0, y0), (bw, bh) in zip(offsets, sizes):
        cover[y0:y0 + bh, x0:x0 + bw] += 1
    assert cover.max() == 1 and cover.sum() == sum(bw * bh for bw, bh in sizes)


def test_object_without_a_grid_shows_no_emission(scene):
    from lucent import volume_texture as vt
    atlas, layout = pack(_constant_grid((1.0, 1.0, 1.0)))
    vt.upload(atlas)
    _xz_plane(0.5, 0.0, _grid_material('nogrid'))
    _camera(scene, (0.0, -2.0, 0.0), (math.radians(90), 0, 0), 0.5)
    _setup_render(scene, 'BLENDER_EEVEE', res=8)
    assert _render(scene, 'nogrid').max() < 1e-4


_PLAYER = """
import bpy, numpy as np, sys
sc = bpy.context.scene
assert 'lucent' not in bpy.context.preferences.addons
sc.frame_set(int(sys.argv[-2]))
sc.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
"""


def test_exr_sequence_plays_without_the_addon(scene):
    """A two-frame sequence (half-float OpenEXR files, placement keyed per frame) saved in a .blend
    renders frame 2's grid at frame 2 in a Blender that has no Lucent add-on enabled."""
    from lucent import volume_texture as vt
    tmp = tempfile.mkdtemp(prefix='lucent_vseq_')
    vals = {1: (0.2, 0.2, 0.2), 2: (0.7, 0.1, 0.4)}
    ob = _xz_plane(0.5, 0.0, _grid_material('seq'))
    for f, v in vals.items():
        atlas, layout = pack(_constant_grid(v, (4, 4, 3 + f)))  # a different size each frame
        img = bpy.data.images.new(f'frame{f}', atlas.shape[1], atlas.shape[0], float_buffer=True, is_data=True)
        img.pixels.foreach_set(atlas.ravel())
        img.filepath_raw = os.path.join(tmp, f'radiance_{f:04d}.exr')
        img.file_format = 'OPEN_EXR'
        img.use_half_precision = True
        img.save()
        bpy.data.images.remove(img)
        vt.set_placement(ob, vt.placement((-0.3, -0.3, -0.3), 0.15, (4, 4, 3 + f), layout, (0, 0),
                                          (atlas.shape[1], atlas.shape[0])), frame=f)
    vt.use_sequence(os.path.join(tmp, 'radiance_0001.exr'), 1, 2)
    _camera(scene, (0.0, -2.0, 0.0), (math.radians(90), 0, 0), 0.5)
    _setup_render(scene, 'CYCLES', res=8)
    blend = os.path.join(tmp, 'seq.blend')
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    player = os.path.join(tmp, 'player.py')
    with open(player, 'w') as fh:
        fh.write(_PLAYER)
    out = os.path.join(tmp, 'frame2.exr')
    env = dict(os.environ)
    env.pop('DISPLAY', None)
    env['EGL_PLATFORM'] = 'surfaceless'
    r = subprocess.run([bpy.app.binary_path, '--factory-startup', '-b', blend, '-noaudio', '--python-exit-code', '1',
                        '--python', player, '--', '2', out], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    img = bpy.data.images.load(out)
    px = np.array(img.pixels[:], np.float32).reshape(8, 8, 4)[2:-2, 2:-2, :3].reshape(-1, 3).mean(0)
    bpy.data.images.remove(img)
    print(f'RESULT sequence frame 2 without the add-on {px}')
    assert np.allclose(px, vals[2], atol=3e-3)
