"""Each frame is voxelized once: whatever the medium source, every entry point (the Bake Frame
operator, the live preview, the sequence bake) makes one engine `bake` call per baked object per
frame and none of the calls the add-on used to make for a medium (voxelize, material_coords,
carry_vertex_field, sample_grid, voxelize_on): the engine evaluates the medium on its own grid.
The native module's functions are wrapped to count the calls."""

import math

import bpy
import numpy as np
import pytest

from conftest import add_sun, translucent_material

COUNTED = ('bake', 'voxelize', 'material_coords', 'carry_vertex_field', 'sample_grid', 'voxelize_on')


def _cube(name, x, cuts=1):
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(x, 0.0, 0.0))
    ob = bpy.context.active_object
    ob.name = name
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=cuts)
    bpy.ops.object.mode_set(mode='OBJECT')
    ob.data.materials.append(translucent_material(name))
    ob.lucent.enabled = True
    return ob


def _field_group():
    tree = bpy.data.node_groups.new("x field", 'GeometryNodeTree')
    tree.outputs.new('NodeSocketFloat', 'Density')
    pos = tree.nodes.new('GeometryNodeInputPosition')
    sep = tree.nodes.new('ShaderNodeSeparateXYZ')
    add = tree.nodes.new('ShaderNodeMath')
    add.operation = 'MULTIPLY_ADD'
    add.inputs[1].default_value = 5.0
    add.inputs[2].default_value = 1.5
    out = tree.nodes.new('NodeGroupOutput')
    tree.links.new(pos.outputs[0], sep.inputs[0])
    tree.links.new(sep.outputs['X'], add.inputs[0])
    tree.links.new(add.outputs[0], out.inputs['Density'])
    return tree


@pytest.fixture
def every_source(scene, tmp_path):
    """Six enabled cubes, one per medium source kind (and one with an inclusion), lit by a sun;
    the cube 'field' bends with a Simple Deform modifier so frames differ."""
    from lucent import bridge, media
    ln = bridge.native()
    media.clear_cache()
    add_sun(energy=10.0, rotation=(math.radians(30), 0, 0))
    plain = _cube('plain', -1.0)
    field = _cube('field', -0.6, cuts=3)
    field.lucent.medium_source = 'FIELD'
    field.lucent.medium_field = _field_group()
    bend = field.modifiers.new('bend', 'SIMPLE_DEFORM')
    bend.deform_method = 'BEND'
    bend.angle = 0.0
    bend.keyframe_insert('angle', frame=1)
    bend.angle = math.radians(40)
    bend.keyframe_insert('angle', frame=3)

    path = str(tmp_path / "grid.vdb")
    ln.write_vdb(path, {'density': np.linspace(0.5, 2.0, 8 ** 3, dtype=np.float32).reshape(8, 8, 8)},
                 (-0.2, -0.2, -0.2), 0.05)
    vd = bpy.data.volumes.new("grid")
    vd.filepath = path
    vol = bpy.data.objects.new("grid", vd)
    scene.collection.objects.link(vol)
    volume = _cube('volume', -0.2)
    vol.parent = volume
    volume.lucent.medium_source = 'VOLUME'
    volume.lucent.medium_volume = vol
    volume.lucent.medium_grid = 'density'

    painted = _cube('painted', 0.2, cuts=2)
    a = painted.data.attributes.new("veins", 'FLOAT', 'POINT')
    a.data.foreach_set('value', np.linspace(0.5, 3.0, len(painted.data.vertices), dtype=np.float32))
    painted.lucent.medium_source = 'ATTRIBUTE'
    painted.lucent.medium_attribute = 'veins'

    array = _cube('array', 0.6)
    array.lucent.medium_source = 'ARRAY'
    media.set_array('array', np.full((6, 6, 6), 2.0, np.float32), (0.45, -0.15, -0.15), 0.05)

    host = _cube('host', 1.0)
    bpy.ops.mesh.primitive_ico_sphere_add(radius=0.05, subdivisions=2, location=(1.0, 0.0, 0.0))
    pit = bpy.context.active_object
    pit.name = 'pit'
    pit.data.materials.append(translucent_material('pit', radius=(0.003, 0.0015, 0.0008)))
    coll = bpy.data.collections.new("inclusions")
    for c in list(pit.users_collection):
        c.objects.unlink(pit)
    scene.collection.children.link(coll)
    coll.objects.link(pit)
    host.lucent.medium_inclusions = coll
    scene.lucent.backend = 'CPU'
    scene.frame_set(1)  # evaluates the keyed bend at frame 1 (the last value set was frame 3's)
    yield [plain, field, volume, painted, array, host]
    media.set_array('array', None, None, None)
    bpy.data.collections.remove(coll)
    for o in (pit, vol):
        if o.name in bpy.data.objects:
            bpy.data.objects.remove(o)


@pytest.fixture
def counts(monkeypatch, lucent):
    """{native function name: calls} from here on."""
    from lucent import bridge
    ln = bridge.native()
    n = {k: 0 for k in COUNTED}
    for name in COUNTED:
        real = getattr(ln, name)

        def wrapped(*a, _real=real, _name=name, **k):
            n[_name] += 1
            return _real(*a, **k)
        monkeypatch.setattr(ln, name, wrapped)
    return n


def _once_per_object(n, objects, frames=1):
    assert n == dict({k: 0 for k in COUNTED}, bake=len(objects) * frames), n


def test_bake_frame_operator(every_source, counts):
    sc = bpy.context.scene
    for f in (1, 3):
        sc.frame_set(f)
        for k in counts:
            counts[k] = 0
        assert bpy.ops.lucent.bake_frame() == {'FINISHED'}, sc.lucent.last_message
        print(f"RESULT engine calls, Bake Frame, frame {f}: {counts}")
        _once_per_object(counts, every_source)
        assert sc.lucent.last_message.startswith(f"{len(every_source)} baked"), sc.lucent.last_message


def test_live_preview_step(every_source, counts):
    from lucent import handlers
    sc = bpy.context.scene
    sc.lucent.debounce = 0.0
    handlers.reset()
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), reason='frame', force=True) == 'baked'
    _once_per_object(counts, every_source)
    for k in counts:
        counts[k] = 0
    sc.frame_set(3)  # only the bending cube changed
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), reason='frame') == 'baked'
    print(f"RESULT engine calls, live preview after a frame change: {counts}")
    _once_per_object(counts, [every_source[1]])


def test_sequence_bake(every_source, counts, tmp_path):
    from lucent import sequence
    job = sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=str(tmp_path)).prepare()
    job.run()
    print(f"RESULT engine calls, sequence of 3 frames: {counts}")
    _once_per_object(counts, every_source, frames=3)
    assert all(r["objects"][o.name]["status"] == "baked" for r in job.records for o in every_source)
