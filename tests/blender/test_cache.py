"""Per-frame caches in Blender: the round trip through a saved and reloaded .blend, playback without
recomputing, stale and topology checks (issue 3). The file format alone (files that never look
complete, atomic writes) is tests/python/test_addon_cache.py's."""
import numpy as np

import _seq_common as C

C.enable()

import bmesh  # noqa: E402
import bpy  # noqa: E402
from lucent import bridge, cache, playback, sequence  # noqa: E402


def attribute(ob):
    a = ob.data.attributes.get("lucent_radiance")
    if a is None:
        return None
    buf = np.empty(len(ob.data.vertices) * 4, np.float32)
    a.data.foreach_get("color", buf)
    return buf.reshape(-1, 4)[:, :3]


def refuse_engine(monkeypatch):
    """Makes any engine call fail from here on, so a test proves playback does not recompute."""
    calls = []

    def refuse(*a, **k):
        calls.append(1)
        raise AssertionError("playback called the engine")

    monkeypatch.setattr(bridge, "bake", refuse)
    return calls


def test_round_trip_through_a_reloaded_blend_without_recomputing(lucent, tmp_path, monkeypatch):
    # Not on conftest's `scene`: reloading replaces the scene that fixture holds.
    C.demo_scene()
    blend = str(tmp_path / "demo.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    assert bpy.ops.lucent.bake_sequence(frame_start=1, frame_end=4) == {"FINISHED"}
    root = str(tmp_path / "lucent_cache")  # the default: //lucent_cache/ next to the .blend
    assert cache.cached_frames(root) == [1, 2, 3, 4]
    bpy.ops.wm.save_mainfile()
    bpy.ops.wm.open_mainfile(filepath=blend)

    calls = refuse_engine(monkeypatch)
    scene = bpy.context.scene
    assert playback.scene_cache_dir(scene, bpy.context) == root
    ob = bpy.data.objects["Suzanne"]
    for f in (3, 1, 4):
        scene.frame_set(f)
        want, status = cache.lookup(root, "Suzanne", f)
        assert status == "hit"
        assert playback._state["last_report"] == {"Suzanne": "hit"}
        np.testing.assert_array_equal(attribute(ob), want)
    assert calls == []
    bpy.ops.wm.read_homefile(use_empty=True)  # leave an unsaved file for the tests after this one
    assert hasattr(bpy.types.Scene, "lucent")


def test_stale_cache_is_not_used(scene, tmp_path, monkeypatch):
    C.demo_scene()
    root = str(tmp_path)
    sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare().run()
    calls = refuse_engine(monkeypatch)
    ob = bpy.data.objects["Suzanne"]
    scene.frame_set(1)
    before = attribute(ob).copy()
    bpy.data.objects["Back Sun"].data.energy *= 3.0
    scene.frame_set(2)
    assert playback._state["last_report"] == {"Suzanne": "stale"}
    assert before is not None
    # Neither the stale entry nor frame 1's light is shown as frame 2's; the object says why (issue 13).
    assert attribute(ob) is None and "stale" in ob.lucent.last_message
    assert calls == []


def test_live_preview_does_not_rebake_a_frame_the_cache_served(scene, tmp_path, monkeypatch):
    C.demo_scene()
    root = str(tmp_path)
    sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare().run()
    scene.lucent.live_preview = True
    try:
        calls = refuse_engine(monkeypatch)
        scene.frame_set(2)
        scene.frame_set(1)
        assert playback._state["last_report"] == {"Suzanne": "hit"}
        assert playback.served_from_cache(scene)
        assert calls == []  # neither playback nor the live preview called the engine
    finally:
        scene.lucent.live_preview = False


def test_topology_change_is_detected_and_rebaked(scene, tmp_path):
    C.demo_scene()
    root = str(tmp_path)
    sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare().run()
    ob = bpy.data.objects["Suzanne"]
    n0 = len(ob.data.vertices)
    bm = bmesh.new()
    bm.from_mesh(ob.data)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:40], cuts=1)
    bm.to_mesh(ob.data)
    bm.free()
    ob.data.update()
    assert len(ob.data.vertices) > n0
    scene.frame_set(2)
    assert playback._state["last_report"]["Suzanne"] in ("topology", "stale")
    dg = bpy.context.evaluated_depsgraph_get()
    report = playback.apply_cache(bpy.context, scene, dg, root, 2)
    assert report == {"Suzanne": "topology"}
    job = sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare()
    job.run()
    assert [r["objects"]["Suzanne"]["status"] for r in job.records] == ["baked", "baked"]
    r, status = cache.lookup(root, "Suzanne", 2, num_points=len(ob.data.vertices))
    assert status == "hit" and r.shape[0] == len(ob.data.vertices)
