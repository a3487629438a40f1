"""Heterogeneous medium sources in headless Blender (issue 5; addon/media.py): each source's
description (a MediumSpec the engine evaluates) stands for the expected field against an analytic
one, the rest pose follows a shape-key deformation, the field cache answers an unchanged medium,
and bad sources (missing attribute, open inclusion, a bad grid) fail with a clear message."""

import math

import bpy
import numpy as np
import pytest

from conftest import add_sun, translucent_material


def _cube(size=0.2, location=(0.0, 0.0, 0.0), name="block", cuts=0):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    ob = bpy.context.active_object
    ob.name = name
    if cuts:
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.subdivide(number_cuts=cuts)
        bpy.ops.object.mode_set(mode='OBJECT')
    return ob


def _linear_x_group(a=1.0, b=5.0):
    """GN field group: Density = a + b * (Position.x + 0.1) (positive on the 0.2 m cube)."""
    tree = bpy.data.node_groups.new("linear x", 'GeometryNodeTree')
    tree.outputs.new('NodeSocketFloat', 'Density')
    pos = tree.nodes.new('GeometryNodeInputPosition')
    sep = tree.nodes.new('ShaderNodeSeparateXYZ')
    add = tree.nodes.new('ShaderNodeMath')
    add.operation = 'MULTIPLY_ADD'
    add.inputs[1].default_value = b
    add.inputs[2].default_value = a + 0.1 * b
    out = tree.nodes.new('NodeGroupOutput')
    tree.links.new(pos.outputs[0], sep.inputs[0])
    tree.links.new(sep.outputs['X'], add.inputs[0])
    tree.links.new(add.outputs[0], out.inputs['Density'])
    return tree


def _density(ob, resolution=24):
    """Gathers ob (media.py describes its medium source) and bakes it once through the bridge with
    return_volume: the engine evaluates the source on the bake's own grid (and refuses a bad one)
    and returns that density. (density, grid, mask of the medium voxels, their centres, notes)."""
    from lucent import bridge, gather
    sc = bpy.context.scene
    dg = bpy.context.evaluated_depsgraph_get()
    settings = gather.bake_settings(sc, ob).replace(resolution=resolution, return_volume=True)
    job = gather.gather_object(ob, sc, dg, settings=settings)
    job.points = job.points[:1]  # the medium is what is tested here, not the sampling
    if not job.lights:
        job.lights = [{'type': 'SUN', 'direction': (0.0, 0.0, -1.0), 'strength': 1.0}]
    res = bridge.bake(job, settings)
    g, dens = res['grid'], res['density']
    mask = g.solid | g.surface
    centres = g.origin + (np.argwhere(mask) + 0.5) * g.voxel_size
    return dens, g, mask, centres, job.notes


def _errors():
    """What a bad source raises: MediaError from media.py (GatherError through gather_object), or
    the engine's refusal through the bridge."""
    from lucent import bridge, gather, media
    return (gather.GatherError, media.MediaError, bridge.BridgeError)


def test_field_source_matches_analytic_field(scene):
    from lucent import media
    media.clear_cache()
    ob = _cube(location=(0.3, 0.0, 0.0))          # object space = world - (0.3, 0, 0)
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = _linear_x_group()
    dens, g, mask, c, _ = _density(ob)
    want = 1.0 + 5.0 * (c[:, 0] - 0.3 + 0.1)
    err = np.abs(dens[mask] - want)
    print(f"RESULT field linear max err {err.max():.4g} (range {want.min():.3g}..{want.max():.3g})")
    assert err.max() < 0.02 * want.max()


def test_noise_field_lattice_matches_direct_evaluation(scene):
    """A Noise Texture field sampled through the cached rest lattice agrees with the same group
    evaluated directly at the voxel centres (what a Cycles volume shader sees on a static mesh)."""
    from lucent import fields, media
    media.clear_cache()
    ob = _cube()
    tree = bpy.data.node_groups.new("noise", 'GeometryNodeTree')
    tree.outputs.new('NodeSocketFloat', 'Density')
    pos = tree.nodes.new('GeometryNodeInputPosition')
    noise = tree.nodes.new('ShaderNodeTexNoise')
    noise.inputs['Scale'].default_value = 4.0
    noise.inputs['Detail'].default_value = 0.0
    out = tree.nodes.new('NodeGroupOutput')
    tree.links.new(pos.outputs[0], noise.inputs['Vector'])
    tree.links.new(noise.outputs['Fac'], out.inputs['Density'])
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = tree
    dens, g, mask, c, _ = _density(ob, resolution=32)
    direct, ch = fields.evaluate_field(tree, c)
    assert ch == 1
    err = np.abs(dens[mask] - direct)
    print(f"RESULT noise lattice vs direct: mean {err.mean():.4f} max {err.max():.4f} (field std {direct.std():.4f})")
    assert err.mean() < 0.25 * direct.std()
    assert direct.std() > 0.02   # the field does vary


def test_rest_pose_follows_shape_key_stretch(scene):
    """A shape key stretches the cube to twice its length in x: the field (a function of rest x)
    read at a deformed voxel is the field at x / 2, not at x."""
    from lucent import media
    media.clear_cache()
    ob = _cube(cuts=2)
    ob.shape_key_add(name="Basis")
    k = ob.shape_key_add(name="Stretch")
    for p in k.data:
        p.co.x *= 2.0
    k.value = 1.0
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = _linear_x_group()
    dens, g, mask, c, _ = _density(ob, resolution=32)
    # Voxels nearer an end cap (x = +-0.2) than a side face map through the cap's frame, which does
    # not see a stretch along its normal (docs/media.md, Limits): compare where side faces are nearer.
    mid = np.abs(c[:, 0]) < 0.07
    want_rest = 1.0 + 5.0 * (c[mid, 0] / 2 + 0.1)
    want_deformed = 1.0 + 5.0 * (c[mid, 0] + 0.1)
    err = np.abs(dens[mask][mid] - want_rest)
    print(f"RESULT shape-key stretch: max err vs rest {err.max():.4g}, "
          f"vs deformed {np.abs(dens[mask][mid] - want_deformed).max():.4g}")
    assert err.max() < 0.05
    assert np.abs(dens[mask][mid] - want_deformed).max() > 0.12   # 5 x / 2 at |x| = 0.07: 0.175


def test_volume_file_source_in_volume_object_space(scene, tmp_path):
    from lucent import bridge, media
    media.clear_cache()
    ln = bridge.native()
    shape, h, origin = (12, 12, 12), 0.025, np.array([-0.15, -0.15, -0.15])
    I = np.arange(shape[0])[:, None, None] * np.ones(shape)
    xs = origin[0] + (I + 0.5) * h                  # volume-local x of each voxel centre
    path = str(tmp_path / "lin.vdb")
    ln.write_vdb(path, {'density': (2.0 + 10.0 * (xs + 0.15)).astype(np.float32)}, origin, h)
    vd = bpy.data.volumes.new("lin")
    vd.filepath = path
    vol = bpy.data.objects.new("lin", vd)
    scene.collection.objects.link(vol)
    vol.location = (0.05, 0.0, 0.0)                # volume-local x = world x - 0.05
    ob = _cube()
    ob.lucent.medium_source = 'VOLUME'
    ob.lucent.medium_volume = vol
    ob.lucent.medium_grid = 'density'
    dens, g, mask, c, _ = _density(ob)
    local_x = c[:, 0] - 0.05
    want = 2.0 + 10.0 * (np.clip(local_x, -0.15 + h / 2, 0.15 - h / 2) + 0.15)
    inside = np.abs(local_x) <= 0.15             # the grid covers local [-0.15, 0.15]
    err = np.abs(dens[mask][inside] - want[inside])
    print(f"RESULT volume file max err {err.max():.4g}")
    assert err.max() < 1e-3 * want.max() + 1e-4
    assert (dens[mask][local_x < -0.15 - 1e-6] == 0).all()   # beyond the grid: its background
    ob.lucent.medium_grid = 'temperature'
    with pytest.raises(_errors(), match="no grid named 'temperature'"):
        _density(ob)
    bad = tmp_path / "bad.vdb"
    bad.write_bytes(b"not a vdb" * 8)
    vd2 = bpy.data.volumes.new("bad")
    vd2.filepath = str(bad)
    vol.data = vd2
    ob.lucent.medium_grid = ''
    with pytest.raises(_errors()):
        _density(ob)


def test_mesh_to_volume_source(scene):
    """An in-memory grid (Mesh to Volume modifier) is saved and read: voxels inside the source
    mesh are dense, those far outside read the background 0."""
    from lucent import media
    media.clear_cache()
    core = _cube(size=0.1, name="core")
    core.hide_render = True
    vd = bpy.data.volumes.new("m2v")
    vol = bpy.data.objects.new("m2v", vd)
    scene.collection.objects.link(vol)
    mod = vol.modifiers.new("m2v", 'MESH_TO_VOLUME')
    mod.object = core
    mod.resolution_mode = 'VOXEL_SIZE'
    mod.voxel_size = 0.01
    mod.density = 1.0
    mod.exterior_band_width = 0.0001              # default 0.1 m: a dense shell far outside the mesh
    ob = _cube(size=0.3)
    ob.lucent.medium_source = 'VOLUME'
    ob.lucent.medium_volume = vol
    ob.lucent.medium_grid = ''
    dens, g, mask, c, _ = _density(ob)
    d = dens[mask]
    inside = np.abs(c).max(1) < 0.03
    outside = np.abs(c).max(1) > 0.09
    print(f"RESULT mesh to volume: inside mean {d[inside].mean():.3f}, outside max {d[outside].max():.3f}")
    assert d[inside].mean() > 0.9 and d[outside].max() < 1e-6


def test_painted_attribute_and_missing_attribute(scene):
    from lucent import media
    media.clear_cache()
    ob = _cube(cuts=5)
    ob.data.transform(__import__('mathutils').Matrix.Diagonal((3.0, 1.0, 1.0, 1.0)))   # 0.6 x 0.2 x 0.2 bar
    a = ob.data.attributes.new("veins", 'FLOAT', 'POINT')
    co = np.empty(len(ob.data.vertices) * 3, np.float32)
    ob.data.vertices.foreach_get('co', co)
    a.data.foreach_set('value', 1.0 + 4.0 * (co.reshape(-1, 3)[:, 0] + 0.3))
    ob.lucent.medium_source = 'ATTRIBUTE'
    ob.lucent.medium_attribute = 'veins'
    dens, g, mask, c, _ = _density(ob, resolution=48)
    # Along the bar, away from the end caps, a voxel's nearest surface voxel lies straight across
    # (same x), so it reads its own x within half a voxel diagonal.
    sel = (np.abs(c[:, 0]) < 0.18)
    err = np.abs(dens[mask][sel] - (1.0 + 4.0 * (c[sel, 0] + 0.3)))
    print(f"RESULT painted attribute max err {err.max():.4g} (voxel {g.voxel_size:.4f} m, slope 4)")
    assert err.max() <= 4.0 * 0.87 * g.voxel_size + 1e-4
    ob.lucent.medium_attribute = 'bones'
    with pytest.raises(_errors(), match="no attribute 'bones'.*veins"):
        _density(ob)


def test_inclusion_and_open_inclusion(scene):
    from lucent import media
    media.clear_cache()
    host = _cube(size=0.3, name="host")
    host.data.materials.append(translucent_material("host"))
    bpy.ops.mesh.primitive_ico_sphere_add(radius=0.07, subdivisions=3)
    pit = bpy.context.active_object
    pit.name = "pit"
    dense = translucent_material("pit", radius=(0.003, 0.0015, 0.0008))   # 10x the extinction
    pit.data.materials.append(dense)
    coll = bpy.data.collections.new("inclusions")
    scene.collection.children.link(coll)
    coll.objects.link(pit)
    host.lucent.medium_inclusions = coll
    dens, g, mask, c, _ = _density(host, resolution=32)
    assert dens.ndim == 4 and dens.shape[3] == 3
    r = np.linalg.norm(c, axis=1)
    d = dens[mask]
    print(f"RESULT inclusion ratio inside {d[r < 0.05].mean(0)}, outside {d[r > 0.09].mean(0)}")
    np.testing.assert_allclose(d[r < 0.05], 10.0, rtol=0.02)
    np.testing.assert_allclose(d[r > 0.09], 1.0, rtol=1e-6)
    # an open inclusion: delete one face
    bpy.ops.object.select_all(action='DESELECT')
    bpy.context.view_layer.objects.active = pit
    pit.select_set(True)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='DESELECT')
    bpy.ops.object.mode_set(mode='OBJECT')
    pit.data.polygons[0].select = True
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.delete(type='FACE')
    bpy.ops.object.mode_set(mode='OBJECT')
    media.clear_cache()
    with pytest.raises(_errors(), match="inclusion 'pit'.*not closed"):
        _density(host, resolution=32)


def test_cache_timing_and_bake_frame(scene):
    """bake_frame with a field: the medium changes the result, the second identical evaluation is
    a cache hit and faster, changing the field recomputes, and the times reach the Scene panel."""
    from lucent import gather, media, pipeline, writeback
    media.clear_cache()
    ob = _cube(cuts=2)
    ob.data.materials.append(translucent_material())
    ob.lucent.enabled = True
    add_sun(energy=10.0, rotation=(math.radians(30), 0, 0))
    sc = bpy.context.scene
    sc.lucent.backend = 'CPU'   # this test is about the medium, not the backend an earlier test chose
    dg = bpy.context.evaluated_depsgraph_get()
    fr = pipeline.bake_frame(sc, dg)
    assert fr.baked == [ob.name], fr.messages
    homogeneous = writeback.read_radiance(ob).copy()
    tree = _linear_x_group(a=0.2, b=40.0)
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = tree
    fr = pipeline.bake_frame(sc, dg)
    assert fr.baked == [ob.name], fr.messages
    job = fr.jobs[ob.name]
    assert job.medium is not None and not job.medium_cached
    first_ms = job.medium_source_ms
    het = writeback.read_radiance(ob)
    assert np.abs(het - homogeneous).max() > 1e-3
    assert sc.lucent.time_medium_source == pytest.approx(first_ms, rel=1e-3)
    # unchanged: the field lattice cache answers (gather_object runs media.describe)
    s = gather.bake_settings(sc, ob)
    job2 = gather.gather_object(ob, sc, dg, settings=s)
    print(f"RESULT medium source ms first {first_ms:.1f} cached {job2.medium_source_ms:.1f}")
    assert job2.medium_cached and job2.medium_source_ms < first_ms
    # a changed field recomputes (and changes the bake's input hash)
    h1 = gather.input_hash(job2, s)
    tree.nodes['Math'].inputs[1].default_value = 10.0
    job3 = gather.gather_object(ob, sc, dg, settings=s)
    assert not job3.medium_cached and gather.input_hash(job3, s) != h1
    assert not np.allclose(job3.medium.data, job2.medium.data)
    # a missing attribute fails the object with a clear message in bake_frame
    ob.lucent.medium_source = 'ATTRIBUTE'
    ob.lucent.medium_attribute = 'nothing'
    fr = pipeline.bake_frame(sc, dg)
    assert fr.status[ob.name] == 'failed' and any("no attribute 'nothing'" in m for m in fr.messages)
    with pytest.raises(gather.GatherError, match="no attribute 'nothing'"):
        gather.gather_object(ob, sc, dg)


def test_marble_demo_setup(scene):
    from lucent import fields, media
    media.clear_cache()
    bpy.ops.mesh.primitive_monkey_add(size=0.2)
    ob = bpy.context.active_object
    group = fields.setup_marble_demo(ob)
    assert ob.lucent.medium_source == 'FIELD' and ob.lucent.medium_field == group
    dens, g, mask, c, _ = _density(ob, resolution=24)
    d = dens[mask]
    assert d.min() >= 0.3 - 1e-3 and d.max() <= 3.0 + 1e-3 and d.std() > 0.1


def _sphere_marker_group(p0, r):
    """GN field: 10 inside the rest-space sphere (p0, r), 1 elsewhere."""
    tree = bpy.data.node_groups.new("marker", 'GeometryNodeTree')
    tree.outputs.new('NodeSocketFloat', 'Density')
    pos = tree.nodes.new('GeometryNodeInputPosition')
    dist = tree.nodes.new('ShaderNodeVectorMath')
    dist.operation = 'DISTANCE'
    dist.inputs[1].default_value = p0
    lt = tree.nodes.new('ShaderNodeMath')
    lt.operation = 'LESS_THAN'
    lt.inputs[1].default_value = r
    mad = tree.nodes.new('ShaderNodeMath')
    mad.operation = 'MULTIPLY_ADD'
    mad.inputs[1].default_value = 9.0
    mad.inputs[2].default_value = 1.0
    out = tree.nodes.new('NodeGroupOutput')
    tree.links.new(pos.outputs[0], dist.inputs[0])
    tree.links.new(dist.outputs['Value'], lt.inputs[0])
    tree.links.new(lt.outputs[0], mad.inputs[0])
    tree.links.new(mad.outputs[0], out.inputs['Density'])
    return tree


def test_marked_inclusion_follows_a_simple_deform_bend(scene):
    """A bar bent 90 degrees by a Simple Deform modifier: the voxels marked by a rest-space sphere
    have their centroid within a voxel of where the modifier puts the sphere's centre (found by
    bending a copy of the bar that carries one extra loose vertex at the centre)."""
    from lucent import media
    media.clear_cache()
    p0, r = (0.25, 0.0, 0.0), 0.035
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    ob = bpy.context.active_object
    ob.data.transform(__import__('mathutils').Matrix.Diagonal((0.6, 0.12, 0.12, 1.0)))
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=15)
    bpy.ops.object.mode_set(mode='OBJECT')
    probe_me = ob.data.copy()
    n = len(probe_me.vertices)
    probe_me.vertices.add(1)
    probe_me.vertices[n].co = p0
    probe = bpy.data.objects.new("probe", probe_me)
    scene.collection.objects.link(probe)
    probe.hide_render = True
    for o in (ob, probe):
        m = o.modifiers.new("bend", 'SIMPLE_DEFORM')
        m.deform_method = 'BEND'
        m.deform_axis = 'Z'
        m.angle = math.radians(90)
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = _sphere_marker_group(p0, r)
    dens, g, mask, c, _ = _density(ob, resolution=64)
    dg = bpy.context.evaluated_depsgraph_get()
    pe = probe.evaluated_get(dg).to_mesh()
    truth = np.array(pe.vertices[n].co)
    probe.evaluated_get(dg).to_mesh_clear()
    marked = dens[mask] > 5.0
    centroid = c[marked].mean(0)
    drift = np.linalg.norm(centroid - truth) / g.voxel_size
    moved = np.linalg.norm(truth - np.array(p0)) / g.voxel_size
    print(f"RESULT simple-deform bend 90: drift {drift:.2f} voxels ({marked.sum()} marked), "
          f"the centre moved {moved:.1f} voxels")
    assert marked.sum() > 20
    assert moved > 5          # the bend really moved it
    assert drift < 1.0


def test_marked_inclusion_follows_an_armature(scene):
    """A bar skinned to two bones (rigid weights by x), the second bone turned 60 degrees: the
    voxels marked by a rest-space sphere in the turned half sit where the armature puts the
    sphere's centre (a loose vertex with the same weights on a copy of the bar)."""
    from lucent import media
    media.clear_cache()
    p0, r = (0.2, 0.0, 0.0), 0.035
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    ob = bpy.context.active_object
    ob.data.transform(__import__('mathutils').Matrix.Diagonal((0.6, 0.12, 0.12, 1.0)))
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=15)
    bpy.ops.object.mode_set(mode='OBJECT')
    probe_me = ob.data.copy()
    n = len(probe_me.vertices)
    probe_me.vertices.add(1)
    probe_me.vertices[n].co = p0
    probe = bpy.data.objects.new("probe", probe_me)
    scene.collection.objects.link(probe)
    arm_data = bpy.data.armatures.new("rig")
    rig = bpy.data.objects.new("rig", arm_data)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='EDIT')
    b1 = arm_data.edit_bones.new("a")
    b1.head, b1.tail = (-0.3, 0, 0), (0.0, 0, 0)
    b2 = arm_data.edit_bones.new("b")
    b2.head, b2.tail = (0.0, 0, 0), (0.3, 0, 0)
    b2.parent = b1
    bpy.ops.object.mode_set(mode='OBJECT')
    for o in (ob, probe):
        ga, gb = o.vertex_groups.new(name="a"), o.vertex_groups.new(name="b")
        for v in o.data.vertices:
            (gb if v.co.x > 0.0 else ga).add([v.index], 1.0, 'REPLACE')
        m = o.modifiers.new("arm", 'ARMATURE')
        m.object = rig
    pb = rig.pose.bones["b"]
    pb.rotation_mode = 'XYZ'
    pb.rotation_euler = (0.0, 0.0, math.radians(60))    # about the bone's local z: bends in the xy plane
    bpy.context.view_layer.update()
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = _sphere_marker_group(p0, r)
    dens, g, mask, c, _ = _density(ob, resolution=64)
    dg = bpy.context.evaluated_depsgraph_get()
    pe = probe.evaluated_get(dg).to_mesh()
    truth = np.array(pe.vertices[n].co)
    probe.evaluated_get(dg).to_mesh_clear()
    marked = dens[mask] > 5.0
    drift = np.linalg.norm(c[marked].mean(0) - truth) / g.voxel_size
    moved = np.linalg.norm(truth - np.array(p0)) / g.voxel_size
    print(f"RESULT armature 60 deg: drift {drift:.2f} voxels ({marked.sum()} marked), "
          f"the centre moved {moved:.1f} voxels")
    assert marked.sum() > 20 and moved > 5
    assert drift < 1.0
