"""Data safety in Blender (issue 17): a failed, cancelled or killed bake leaves the .blend's data and
the existing cache as they were; a medium source over the memory budget is refused before it is
built; meshes with NaN vertices, no faces or one triangle are reported per object while the others
bake. The CLI's disk, permission and signal cases are tests/blender/test_cli_safety.py's."""
import hashlib
import os
import signal
import subprocess
import time

import numpy as np
import pytest

import _seq_common as C

C.enable()

import bpy  # noqa: E402
from lucent import bridge, cache, fields, gather, pipeline, sequence, writeback  # noqa: E402


def cache_files(root):
    """{path relative to root: blake2b of its bytes} of every file in the cache."""
    out = {}
    for d, _, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            with open(p, "rb") as f:
                out[os.path.relpath(p, root)] = hashlib.blake2b(f.read()).hexdigest()
    return out


def blend_data(scene):
    """What a bake must not change in the open file: the frame, the preview switch, the scene's cache
    properties, and each mesh's vertices and radiance attribute."""
    state = {"frame": (scene.frame_current, scene.frame_subframe), "live": scene.lucent.live_preview,
             "props": {k: scene.get(k) for k in ("lucent_cache_dir", "lucent_cache_overrides")}}
    for ob in scene.objects:
        if ob.type != "MESH":
            continue
        co = np.empty(len(ob.data.vertices) * 3, np.float32)
        ob.data.vertices.foreach_get("co", co)
        rad = writeback.read_radiance(ob)  # what the object shows per vertex (its proxy)
        attrs = sorted(a.name for a in ob.data.attributes)  # the user's mesh itself is never written
        state[ob.name] = (co.tobytes(), None if rad is None else rad.tobytes(), attrs)
    return state


@pytest.fixture
def baked(scene, tmp_path):
    """The demo per vertex, saved, with frames 1-2 cached and shown: (scene, .blend path, cache root)."""
    sc = C.demo_scene()
    sc.lucent.surface = "VERTEX"
    blend = str(tmp_path / "demo.blend")
    root = str(tmp_path / "cache")
    job = sequence.SequenceJob(bpy.context, [1, 2], cache_root=root).prepare()
    job.run()
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    return sc, blend, root


def _snapshot(sc, blend, root):
    with open(blend, "rb") as f:
        return blend_data(sc), cache_files(root), hashlib.blake2b(f.read()).hexdigest()


@pytest.mark.parametrize("how, code", [("failed", sequence.EXIT_BAKE), ("cancelled", sequence.EXIT_CANCELLED)])
def test_a_failed_or_cancelled_bake_leaves_the_blend_and_the_cache_as_they_were(baked, how, code):
    sc, blend, root = baked
    before = _snapshot(sc, blend, root)
    job = sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=root, reuse=False).prepare()

    def baker(j, settings, progress=None):
        if sc.frame_current == 3:
            if how == "failed":
                raise bridge.BridgeError("the engine failed")
            job.cancel_requested = True  # as Esc or Ctrl-C does, inside the engine's call
        return bridge.bake(j, settings, progress=progress)

    job.baker = baker
    with pytest.raises(sequence.JobError) as e:
        job.run()
    assert e.value.code == code
    # Frames 1 and 2 were rebaked to the same bits, frame 3 left nothing: all as it was.
    assert _snapshot(sc, blend, root) == before


def test_a_killed_bake_leaves_the_blend_and_the_cache_as_they_were(baked):
    sc, blend, root = baked
    before = _snapshot(sc, blend, root)
    p = subprocess.Popen(C.cli_command(["--frames", "1-20000", "--no-reuse", "--out", root,
                                        "--resolution", str(C.RES)], blend=blend),
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=C.blender_env())
    try:
        deadline = time.time() + 120
        while len(cache.cached_frames(root)) < 5 and time.time() < deadline and p.poll() is None:
            time.sleep(0.1)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    after = _snapshot(sc, blend, root)
    assert after[0] == before[0] and after[2] == before[2]  # the open file and the .blend on disk
    files = after[1]
    assert {k: files.get(k) for k in before[1]} == before[1]  # frames 1-2: the same bits
    for f in cache.cached_frames(root):  # every frame it finished is whole
        assert cache.lookup(root, "Suzanne", f)[1] == "hit"
    # What the kill left half-written is only temporary files, which the next bake removes.
    job = sequence.SequenceJob(bpy.context, [1], cache_root=root).prepare()
    assert not [n for _, _, ns in os.walk(root) for n in ns if n.startswith(".tmp-")]
    assert job.temporaries_removed == sum(1 for k in files if os.path.basename(k).startswith(".tmp-"))
    job.cancel()


def test_a_medium_over_the_budget_is_refused_before_it_is_built(scene, tmp_path, monkeypatch):
    # Issue 17: the demo at resolution 512 built its medium lattice (tens of GB) before any budget
    # check, and was OOM-killed in a 6 GB limit. Building it here fails the test at once.
    sc = C.demo_scene()
    sc.lucent.surface = "VERTEX"
    sc.lucent.use_cache = False  # an earlier test's cache, remembered on the scene, must not play back here

    def built(*a, **k):
        raise AssertionError("the field lattice was evaluated")

    monkeypatch.setattr(fields, "evaluate_field", built)
    p = bpy.context.preferences.addons["lucent"].preferences
    saved = p.memory_budget_mb
    p.memory_budget_mb = 1024
    try:
        before = blend_data(sc)
        root = str(tmp_path / "cache")
        job = sequence.SequenceJob(bpy.context, [1], cache_root=root, overrides={"resolution": 512}).prepare()
        with pytest.raises(sequence.JobError) as e:  # refused, not computed: evaluate_field above raises
            job.run()
        assert e.value.code == sequence.EXIT_BAKE
        assert "Suzanne" in str(e.value) and "over the memory budget" in str(e.value), str(e.value)
        assert cache.cached_frames(root) == [] and not [n for _, _, ns in os.walk(root) for n in ns]
        assert blend_data(sc) == before
        # The error is a MemoryError where it is raised.
        ob = bpy.data.objects["Suzanne"]
        settings = job.settings["Suzanne"]
        with pytest.raises(MemoryError):
            gather.gather_object(ob, sc, bpy.context.evaluated_depsgraph_get(), settings=settings)
    finally:
        p.memory_budget_mb = saved
        sc.lucent.use_cache = True


def _mesh(sc, name, verts, faces):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    ob = bpy.data.objects.new(name, me)
    sc.collection.objects.link(ob)
    ob.lucent.enabled = True
    return ob


def test_bad_meshes_are_reported_per_object_and_the_others_bake(scene, tmp_path):
    sc = C.demo_scene()
    sc.lucent.surface = "VERTEX"
    cube = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    _mesh(sc, "NaN", [(float("nan"), 0.0, 0.0)] + cube[1:], quads)
    _mesh(sc, "No Faces", cube, [])
    _mesh(sc, "One Triangle", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    fr = pipeline.bake_frame(sc, bpy.context.evaluated_depsgraph_get())
    assert fr.status["Suzanne"] == "baked" and fr.status["One Triangle"] == "baked"
    assert set(fr.errors) == {"NaN", "No Faces"}
    assert "NaN or infinite" in fr.errors["NaN"] and "vertex 0" in fr.errors["NaN"]
    assert "no faces" in fr.errors["No Faces"]
    assert any("'One Triangle'" in m and "no volume" in m for m in fr.messages)
    assert writeback.read_radiance(bpy.data.objects["Suzanne"]) is not None
    for name in ("NaN", "No Faces"):
        assert writeback.read_radiance(bpy.data.objects[name]) is None
    # The sequence bake stops at such a frame (a cache is all its objects) and names each bad object.
    job = sequence.SequenceJob(bpy.context, [1], cache_root=str(tmp_path)).prepare()
    with pytest.raises(sequence.JobError) as e:
        job.run()
    assert e.value.code == sequence.EXIT_BAKE and "'NaN'" in str(e.value) and "'No Faces'" in str(e.value)
    assert cache.cached_frames(str(tmp_path)) == []
