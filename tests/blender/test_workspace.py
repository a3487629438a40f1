"""The engine's kept memory in the add-on (issue 16): bridge keeps one BakeWorkspace per object,
reused frame to frame by the frame pipeline, with the same result as a bake without it, and given
back when a file is opened (load_pre) and when the live preview is switched off; the panel's steps
(gather, engine call, write-back) are each timed."""

import math

import bpy
import numpy as np
import pytest

from conftest import add_sphere, add_sun, translucent_material


@pytest.fixture
def lit_sphere(scene):
    from lucent import bridge
    bridge.release_workspaces()
    scene.lucent.backend = 'CPU'  # the workspace serves the CPU backend; an earlier test may have chosen the GPU
    scene.lucent.model = 'PAPER'
    ob = add_sphere(radius=0.05, material=translucent_material(), segments=24, rings=12)
    ob.lucent.enabled = True
    add_sun(energy=10.0, rotation=(math.radians(90), 0, 0))
    yield ob
    bridge.release_workspaces()


def _workspace(name):
    from lucent import bridge
    return bridge._WORKSPACES[name][0]


def test_one_workspace_per_object_reused_across_frames(lit_sphere):
    from lucent import bridge, pipeline, writeback
    sc = bpy.context.scene
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    ws = _workspace(lit_sphere.name)
    maps, first = ws.maps, writeback.read_radiance(lit_sphere)
    assert ws.bakes == 1 and maps > 0 and bridge.workspace_bytes() == ws.bytes > 0
    lit_sphere.location.x += 0.01  # the next frame: moved, same size of grid
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    lit_sphere.location.x = 0.0  # exactly back (-= 0.01 would leave a float32 residue)
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    assert _workspace(lit_sphere.name) is ws and ws.bakes == 3
    assert ws.maps == maps, "a frame of the same size mapped new buffers"
    # Back where it started: the same bits as the first frame, whatever the buffers held.
    assert writeback.read_radiance(lit_sphere).tobytes() == first.tobytes()


def test_given_back_on_load_pre_and_when_the_preview_stops(lit_sphere):
    from lucent import bridge, handlers, pipeline
    sc = bpy.context.scene
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    ws = _workspace(lit_sphere.name)
    assert ws.bytes > 0
    handlers.on_load_pre()
    assert ws.bytes == 0 and bridge.workspace_bytes() == 0 and not bridge._WORKSPACES
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    ws = _workspace(lit_sphere.name)
    assert ws.bytes > 0
    handlers.live_preview_changed(sc, False)
    assert ws.bytes == 0 and bridge.workspace_bytes() == 0


def test_a_resolution_change_releases_and_rebakes_exactly(lit_sphere):
    from lucent import bridge, pipeline, writeback
    sc = bpy.context.scene
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    ws = _workspace(lit_sphere.name)
    sc.lucent.resolution = sc.lucent.resolution + 8
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    assert ws.releases == 1
    kept = writeback.read_radiance(lit_sphere)
    bridge.release_workspaces()
    pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())  # a fresh workspace
    assert writeback.read_radiance(lit_sphere).tobytes() == kept.tobytes()


def test_every_step_of_the_frame_is_timed(lit_sphere):
    from lucent import pipeline
    sc = bpy.context.scene
    fr = pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    s = sc.lucent
    assert fr.gather_ms > 0 and fr.engine_call_ms > 0 and fr.writeback_ms > 0
    assert (s.time_gather, s.time_engine_call, s.time_writeback) == pytest.approx(
        (fr.gather_ms, fr.engine_call_ms, fr.writeback_ms), rel=1e-6)
    # The engine call holds the engine's own total; the add-on time is gather plus write-back.
    assert s.time_engine_call >= s.time_total
    assert s.time_addon == pytest.approx(fr.gather_ms + fr.writeback_ms, rel=1e-6)
    assert np.isfinite([s.time_gather, s.time_engine_call, s.time_writeback]).all()
