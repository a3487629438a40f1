"""Per-frame caches in Blender: the round trip through a saved and reloaded .blend, playback without
recomputing, stale and topology checks (issue 3); a failed rebake that keeps the other objects' files, a key without
threads or budget, the clamped budget preference (issue 17). The file format alone (files that never look
complete, atomic writes) is tests/python/test_addon_cache.py's."""
import numpy as np
import pytest

import _seq_common as C

C.enable()

import bmesh  # noqa: E402
import bpy  # noqa: E402
from lucent import bridge, cache, playback, sequence  # noqa: E402


def attribute(ob):
    """The radiance on ob's evaluated geometry (where per vertex writes it), or None."""
    me = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    a = me.attributes.get("lucent_radiance")
    if a is None:
        return None
    buf = np.empty(len(me.vertices) * 4, np.float32)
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
    # Not on conftest's `scene`: reloading replaces the scene that fixture holds. Per vertex: the
    # demo shows its result per pixel, which writes no attribute.
    C.demo_scene().lucent.surface = "VERTEX"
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


def _two_objects():
    """The demo with the result per vertex (a rebake reuses what it can) and a second, single-user
    Suzanne beside the first; names sort 'Suzanne', 'Suzanne.B', so B bakes second."""
    scene = C.demo_scene()
    scene.lucent.surface = "VERTEX"
    src = bpy.data.objects["Suzanne"]
    ob = src.copy()
    ob.data = src.data.copy()
    ob.name = "Suzanne.B"
    ob.location.x += 3.0
    scene.collection.objects.link(ob)
    return scene


@pytest.mark.parametrize("how", ["inputs changed", "no reuse"])
def test_a_rebake_that_fails_on_its_second_object_keeps_the_first_objects_cache(scene, tmp_path, how):
    # Issue 17: the failed rebake removed Suzanne's file for the frame, so her cache hit became 'corrupt'.
    _two_objects()
    root = str(tmp_path)
    sequence.SequenceJob(bpy.context, [1], cache_root=root).prepare().run()
    before = {n: cache.lookup(root, n, 1) for n in ("Suzanne", "Suzanne.B")}
    assert {n: s for n, (_, s) in before.items()} == {"Suzanne": "hit", "Suzanne.B": "hit"}
    if how == "inputs changed":
        bpy.data.objects["Back Sun"].data.energy *= 2.0

    def baker(job, settings, progress=None):
        if job.object == "Suzanne.B":
            raise bridge.BridgeError("disk on fire")
        return bridge.bake(job, settings, progress=progress)

    job = sequence.SequenceJob(bpy.context, [1], cache_root=root, baker=baker, reuse=(how != "no reuse")).prepare()
    with pytest.raises(sequence.JobError) as e:
        job.run()
    assert e.value.code == sequence.EXIT_BAKE and "Suzanne.B" in str(e.value)
    for name, (rad, _) in before.items():
        got, status = cache.lookup(root, name, 1)  # under the manifest's own keys: still the old bake
        assert status == "hit", (name, status)
        np.testing.assert_array_equal(got, rad)
        assert len(cache.object_files(root, name, 1)) == 1  # the new bake's file is gone, the old one kept


def test_a_rebake_of_one_object_keeps_the_others_entries(scene, tmp_path):
    _two_objects()
    root = str(tmp_path)
    sequence.SequenceJob(bpy.context, [1], cache_root=root).prepare().run()
    sequence.SequenceJob(bpy.context, [1], objects=["Suzanne"], cache_root=root, reuse=False).prepare().run()
    assert {n: cache.lookup(root, n, 1)[1] for n in ("Suzanne", "Suzanne.B")} == {"Suzanne": "hit", "Suzanne.B": "hit"}


def _prefs():
    return bpy.context.preferences.addons["lucent"].preferences


def test_threads_and_the_memory_budget_keep_cache_hits(scene, tmp_path):
    # Issue 17: the key held the thread count and the budget, so changing either invalidated every cache.
    C.demo_scene().lucent.surface = "VERTEX"
    root = str(tmp_path)
    p = _prefs()
    saved = (p.threads, p.memory_budget_mb)
    try:
        p.threads, p.memory_budget_mb = 0, 2048
        sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare().run()
        p.threads, p.memory_budget_mb = 1, 1024
        job = sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare()
        job.run()
        assert [r["objects"]["Suzanne"]["status"] for r in job.records] == ["reused", "reused"]
        bpy.context.scene.frame_set(2)
        dg = bpy.context.evaluated_depsgraph_get()
        assert playback.apply_cache(bpy.context, bpy.context.scene, dg, root, 2) == {"Suzanne": "hit"}
    finally:
        p.threads, p.memory_budget_mb = saved


def test_the_budget_preference_is_clamped_to_the_machines_memory(lucent):
    from lucent import memory, preferences

    p = _prefs()
    saved = p.memory_budget_mb
    try:
        p.memory_budget_mb = 1 << 20  # 1 TiB, the property's maximum
        total = memory.total_bytes() >> 20
        assert preferences.BUDGET_MIN_MB <= p.memory_budget_mb <= total, (p.memory_budget_mb, total)
        assert preferences.get()["memory_budget_mb"] <= total
        p.memory_budget_mb = 100  # a value the machine has stays as it is
        assert p.memory_budget_mb == 100 and preferences.get()["memory_budget_mb"] == 100
    finally:
        p.memory_budget_mb = saved
