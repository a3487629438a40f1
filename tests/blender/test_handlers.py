"""handlers.py: the live preview's step function rebakes only what changed, never loops on its own
attribute write, never re-enters, debounces edits and follows frame changes.

The engine is replaced by a stand-in here (radiance = the sample points' height), so that these
tests check the handler logic alone; test_bake_frame.py runs the real engine."""

import time

import bpy
import numpy as np
import pytest

from conftest import add_sphere, add_sun, translucent_material


@pytest.fixture
def fake_engine(monkeypatch):
    from lucent import bridge
    calls = []

    def bake(job, settings, progress=None):
        calls.append(job.object)
        if progress is not None and progress(0.5):
            raise bridge.Cancelled("cancelled")
        p = job.points
        rad = np.repeat(p[:, 2:3] - p[:, 2].min(), 3, axis=1).astype(np.float32)
        return {'radiance': rad, 'times': {'total_ms': 1.0}}
    monkeypatch.setattr(bridge, 'bake', bake)
    return calls


@pytest.fixture
def live(scene, fake_engine):
    """An enabled sphere and a sun with the live preview on; the update that switching it on causes
    is flushed (it bakes once), then the log and the stand-in's calls are cleared."""
    from lucent import handlers
    ob = add_sphere(radius=1.0, material=translucent_material())
    ob.lucent.enabled = True
    add_sun()
    scene.lucent.debounce = 0.0
    scene.lucent.live_preview = True
    bpy.context.evaluated_depsgraph_get()
    handlers.reset()
    fake_engine.clear()
    return ob


def test_handlers_are_persistent(lucent):
    from lucent import handlers
    for _, fn in handlers.HANDLERS:
        assert hasattr(fn, '_bpy_persistent'), fn.__name__  # what bpy.app.handlers.persistent sets


def test_step_skips_when_nothing_changed(live, fake_engine):
    from lucent import handlers, writeback
    sc = bpy.context.scene
    sc.lucent["live_preview"] = False  # drive step() by hand only
    dg = bpy.context.evaluated_depsgraph_get()
    assert handlers.step(sc, dg, force=True) == 'baked'
    assert writeback.read_radiance(live) is not None
    assert handlers.step(sc, dg) == 'skipped'
    assert fake_engine == [live.name]
    live.location.z += 1.0  # moves the world-space vertices: inputs changed
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get()) == 'baked'
    assert len(fake_engine) == 2
    sc.objects['sun'].data.energy = 20.0  # a light changed
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get()) == 'baked'
    sc.lucent.resolution = 48  # a setting changed
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get()) == 'baked'
    assert len(fake_engine) == 4


def test_own_write_does_not_loop(live, fake_engine):
    from lucent import handlers
    # Drive it through Blender's depsgraph updates, as in the UI: the first update bakes and writes
    # the attribute; that write tags the mesh, whose update must not bake again.
    live.location.x += 0.5
    for _ in range(4):
        bpy.context.view_layer.update()
    updates = [s for r, s in handlers.state.log if r == 'update']
    assert updates.count('baked') == 1, handlers.state.log
    assert len(fake_engine) == 1


def test_never_reenters(live, fake_engine, monkeypatch):
    from lucent import bridge, handlers
    sc = bpy.context.scene
    inner = []
    real = bridge.bake

    def reentrant(job, settings, progress=None):
        inner.append(handlers.step(sc, bpy.context.evaluated_depsgraph_get(), force=True))
        return real(job, settings, progress)
    monkeypatch.setattr(bridge, 'bake', reentrant)
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), force=True) == 'baked'
    assert inner == ['busy']
    assert not handlers.state.busy


def test_debounce(live, fake_engine):
    from lucent import handlers
    sc = bpy.context.scene
    sc.lucent["live_preview"] = False  # drive step() by hand only
    sc.lucent.debounce = 0.5
    t = time.perf_counter() + 1000.0  # past any bake the fixture made
    dg = bpy.context.evaluated_depsgraph_get()
    assert handlers.step(sc, dg, reason='update', now=t, force=True) == 'baked'
    live.location.x += 1.0
    dg = bpy.context.evaluated_depsgraph_get()
    assert handlers.step(sc, dg, reason='update', now=t + 0.2) == 'debounced'
    assert handlers.step(sc, dg, reason='update', now=t + 0.7) == 'baked'
    # frame changes are not debounced: playback shows every frame
    live.location.x += 1.0
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), reason='frame', now=t + 0.71) == 'baked'


def test_frame_change_rebakes_animated_object(live, fake_engine):
    from lucent import handlers, writeback
    sc = bpy.context.scene
    live.location = (0, 0, 0)
    live.keyframe_insert('location', frame=1)
    live.location = (0, 0, 3)
    live.keyframe_insert('location', frame=5)
    sc.frame_set(1)
    n = len(fake_engine)
    sc.frame_set(5)
    assert len(fake_engine) > n
    assert ('frame', 'baked') in handlers.state.log
    # stand-in radiance is relative height: same shape at both frames, written for each
    assert writeback.read_radiance(live).shape == (len(live.data.vertices), 3)
    n = len(fake_engine)
    sc.frame_set(5)  # same frame again: nothing changed
    assert len(fake_engine) == n


def test_live_preview_off_does_nothing(live, fake_engine):
    from lucent import handlers
    bpy.context.scene.lucent.live_preview = False
    live.location.x += 1
    bpy.context.view_layer.update()
    bpy.context.scene.frame_set(3)
    assert fake_engine == [] and handlers.state.log == []


def test_edit_mode_objects_are_skipped(live, fake_engine):
    from lucent import handlers
    bpy.context.scene.lucent["live_preview"] = False  # drive step() by hand only
    bpy.context.view_layer.objects.active = live
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        assert handlers.step(bpy.context.scene, bpy.context.evaluated_depsgraph_get(), force=True) == 'skipped'
        assert fake_engine == []
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')


def test_playback_uses_draft_quality(live, fake_engine, monkeypatch):
    from lucent import bridge, handlers
    sc = bpy.context.scene
    sc.lucent["live_preview"] = False
    sc.lucent.preset = 'FINAL'
    seen = []
    real = bridge.bake

    def spy(job, settings, progress=None):
        seen.append(settings.resolution)
        return real(job, settings, progress)
    monkeypatch.setattr(bridge, 'bake', spy)
    monkeypatch.setattr(handlers, '_playing', lambda: True)
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), reason='frame', force=True) == 'baked'
    monkeypatch.setattr(handlers, '_playing', lambda: False)
    # stopped: the settings differ from the draft bake's, so the same frame rebakes at full quality
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), reason='frame') == 'baked'
    assert seen == [32, 128]
