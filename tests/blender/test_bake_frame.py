"""bpy.ops.lucent.bake_frame end to end on the engine: the attribute equals the engine called
directly on the gathered arrays; a cancelled or failed bake leaves the data as it was; topology
changes (Subsurf, per-frame Decimate) never write mismatched arrays."""

import math

import bpy
import numpy as np
import pytest

from conftest import add_sphere, add_sun, translucent_material


@pytest.fixture
def lit_sphere(scene):
    ob = add_sphere(radius=0.05, material=translucent_material(), segments=24, rings=12)
    ob.lucent.enabled = True
    add_sun(energy=10.0, rotation=(math.radians(90), 0, 0))  # from behind (+y), as the contract check
    return ob


def test_bake_frame_writes_attribute(lit_sphere):
    from lucent import writeback
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    L = writeback.read_radiance(lit_sphere)
    assert L is not None and L.shape == (len(lit_sphere.data.vertices), 3)
    assert np.isfinite(L).all() and (L >= 0).all()
    lit = (L.max(1) > 1e-4).mean()
    print(f'RESULT bake_frame lit fraction {lit:.3f} max {L.max():.4g}')
    assert lit > 0.05
    # the evaluated mesh carries it too (what the preview and the contract check read)
    me = lit_sphere.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    assert me.attributes['lucent_radiance'].domain == 'POINT'
    s = bpy.context.scene.lucent
    assert s.time_total > 0.0 and s.last_frame == bpy.context.scene.frame_current
    assert 'baked' in s.last_message


def test_attribute_equals_engine_called_directly(lit_sphere):
    from lucent import bridge, gather, pipeline, writeback
    sc = bpy.context.scene
    dg = bpy.context.evaluated_depsgraph_get()
    fr = pipeline.bake_frame(sc, dg)
    assert fr.baked == [lit_sphere.name]
    job = gather.gather_object(lit_sphere, sc, dg)
    s = gather.bake_settings(sc, lit_sphere)
    ln = bridge.native()
    lights = [ln.Light(**{k: v for k, v in d.items() if k != 'name'}) for d in job.lights]
    direct = ln.bake(job.vertices, job.triangles, lights, [ln.Medium(**d) for d in job.media],
                     ln.BakeParams(resolution=s.resolution, rsm_factor=s.rsm_factor, connectivity=s.connectivity,
                                   backend='CPU', model=s.model), points=job.points)
    got = writeback.read_radiance(lit_sphere)
    assert np.allclose(got, np.maximum(direct['radiance'], 0), rtol=1e-6, atol=0), \
        np.abs(got - direct['radiance']).max()


def test_cancel_leaves_data_untouched(lit_sphere):
    from lucent import bridge, pipeline, writeback
    sc = bpy.context.scene
    before = np.full((len(lit_sphere.data.vertices), 3), 0.125, np.float32)
    writeback.write_radiance(lit_sphere, before)
    calls = []

    def cancel(f):
        calls.append(f)
        return True
    with pytest.raises(bridge.Cancelled):
        pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get(), progress=cancel)
    assert calls, "the engine never called progress"
    assert np.array_equal(writeback.read_radiance(lit_sphere), before)


def test_failed_bake_leaves_data_untouched(lit_sphere):
    from lucent import writeback
    before = np.full((len(lit_sphere.data.vertices), 3), 0.25, np.float32)
    writeback.write_radiance(lit_sphere, before)
    prefs = bpy.context.preferences.addons['lucent'].preferences
    old = prefs.memory_budget_mb
    lit_sphere.lucent.use_scene_quality = False
    lit_sphere.lucent.resolution = 1024          # ~1 G voxels
    prefs.memory_budget_mb = 64                  # far too little: the engine refuses before allocating
    try:
        # an ERROR report from an operator called from Python raises RuntimeError
        with pytest.raises(RuntimeError, match='nothing baked'):
            bpy.ops.lucent.bake_frame()
    finally:
        prefs.memory_budget_mb = old
    assert np.array_equal(writeback.read_radiance(lit_sphere), before)
    assert 'failed' in bpy.context.scene.lucent.last_message
    assert 'memory' in lit_sphere.lucent.last_message.lower(), lit_sphere.lucent.last_message


def test_subsurf_bakes_evaluated_vertices(lit_sphere):
    from lucent import writeback
    sub = lit_sphere.modifiers.new('sub', 'SUBSURF')
    sub.levels = 1
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    L = writeback.read_radiance(lit_sphere)
    me = lit_sphere.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    assert len(me.vertices) > len(lit_sphere.data.vertices)
    assert L.shape == (len(me.vertices), 3) and np.isfinite(L).all()
    assert 'lucent_radiance' not in lit_sphere.data.attributes
    a = me.attributes['lucent_radiance']  # the modifier's copy of the result on the evaluated mesh
    buf = np.empty(len(me.vertices) * 4, np.float32)
    a.data.foreach_get('color', buf)
    assert np.allclose(buf.reshape(-1, 4)[:, :3], L) and L.max() > 1e-4


def test_topology_changing_per_frame(lit_sphere):
    from lucent import writeback
    dec = lit_sphere.modifiers.new('dec', 'DECIMATE')
    dec.ratio = 1.0
    dec.keyframe_insert('ratio', frame=1)
    dec.ratio = 0.3
    dec.keyframe_insert('ratio', frame=3)
    sc = bpy.context.scene
    counts = set()
    for f in (1, 2, 3):
        sc.frame_set(f)
        counts.add(len(lit_sphere.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices))
        assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
        L = writeback.read_radiance(lit_sphere)
        assert L.shape == (len(writeback.evaluated_positions(lit_sphere)), 3) and np.isfinite(L).all()
    assert len(counts) > 1  # the evaluated topology really changed


def test_several_materials(lit_sphere):
    from lucent import writeback
    lit_sphere.data.materials.append(translucent_material('dense', radius=(0.002, 0.002, 0.002)))
    mi = np.zeros(len(lit_sphere.data.polygons), np.int32)
    mi[::2] = 1
    lit_sphere.data.polygons.foreach_set('material_index', mi)
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    assert np.isfinite(writeback.read_radiance(lit_sphere)).all()


def test_no_enabled_object(scene):
    add_sun()
    assert bpy.ops.lucent.bake_frame() == {'CANCELLED'}


def test_linked_duplicates_bake_apart(lit_sphere):
    from lucent import writeback
    dup = bpy.data.objects.new('dup', lit_sphere.data)
    bpy.context.scene.collection.objects.link(dup)
    dup.location.x = 0.5
    dup.lucent.enabled = True
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}  # each object has its own proxy
    assert dup.data == lit_sphere.data
    a, b = writeback.read_radiance(lit_sphere), writeback.read_radiance(dup)
    assert a is not None and b is not None and a.shape == b.shape
    assert bpy.ops.lucent.bake_frame(make_single_user=True) == {'FINISHED'}
    assert dup.data != lit_sphere.data


def test_cancel_from_another_thread_as_esc_does(lit_sphere):
    """The UI path: the engine runs on a worker thread (no bpy there) and the main thread raises the
    cancel flag, which the progress callback returns; nothing is written."""
    import threading
    from lucent import bridge, pipeline, writeback
    sc = bpy.context.scene
    before = np.full((len(lit_sphere.data.vertices), 3), 0.5, np.float32)
    writeback.write_radiance(lit_sphere, before)
    jobs, fr = pipeline.gather_frame(sc, bpy.context.evaluated_depsgraph_get())
    flag = threading.Event()
    seen, errors = [], []

    def progress(f):
        seen.append(f)
        flag.wait(5.0)  # hold the engine at its first poll until the main thread "presses Esc"
        return flag.is_set()

    def work():
        try:
            pipeline.run_engine(jobs, fr, progress)
        except BaseException as e:  # noqa: BLE001
            errors.append(e)
    t = threading.Thread(target=work)
    t.start()
    flag.set()
    t.join(30.0)
    assert not t.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], bridge.Cancelled), errors
    assert fr.results == {}
    assert np.array_equal(writeback.read_radiance(lit_sphere), before)


def test_engine_stage_on_a_worker_thread_as_invoke_does(lit_sphere):
    """The operator's interactive path: pipeline.frame gathers on the main thread, its engine stage
    runs on a worker thread, finish() writes back: the same attribute as the synchronous bake."""
    import threading
    from lucent import pipeline, writeback
    sc = bpy.context.scene
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    want = writeback.read_radiance(lit_sphere).copy()
    writeback.write_radiance(lit_sphere, np.zeros_like(want))
    steps = pipeline.frame(sc, bpy.context.evaluated_depsgraph_get())
    stage = next(steps)
    assert [j.object for j in stage.jobs] == [lit_sphere.name]
    t = threading.Thread(target=stage)
    t.start()
    t.join(60.0)
    assert not t.is_alive() and not np.any(writeback.read_radiance(lit_sphere))  # nothing written yet
    fr = pipeline.finish(steps)
    assert fr.baked == [lit_sphere.name] and sc.lucent.last_message.startswith('1 baked')
    np.testing.assert_array_equal(writeback.read_radiance(lit_sphere), want)
