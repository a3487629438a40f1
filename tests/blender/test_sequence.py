"""The sequence bake: the step function, the operator, cancelling and failures (issue 3)."""
import os

import numpy as np
import pytest

import _seq_common as C

C.enable()

import bpy  # noqa: E402
from lucent import bridge, cache, sequence  # noqa: E402


@pytest.fixture
def demo(scene):
    """The demo scene (Suzanne, back-lit, bending) at a small resolution, on conftest's clean scene."""
    return C.demo_scene()


def test_step_function_bakes_each_frame_and_writes_its_manifest_last(demo, tmp_path):
    scene = demo
    job = sequence.SequenceJob(bpy.context, [1, 7, 12], cache_root=str(tmp_path)).prepare()
    scene_frame = scene.frame_current
    rad = {}
    for f in (1, 7, 12):
        assert cache.read_manifest(str(tmp_path), f) is None
        rec = job.step()
        assert rec["frame"] == f and rec["objects"]["Suzanne"]["status"] == "baked"
        assert cache.read_manifest(str(tmp_path), f) is not None
        r, status = cache.lookup(str(tmp_path), "Suzanne", f)
        assert status == "hit"
        assert np.isfinite(r).all() and (r >= 0).all() and r.max() > 0
        rad[f] = r
        # every engine stage is timed
        for k in ("voxelize_ms", "rsm_ms", "solve_ms", "total_ms", "gather_ms", "cache_write_ms"):
            assert k in rec["stages_ms"]
    assert job.done
    job.finish()
    assert scene.frame_current == scene_frame
    # Suzanne bends: different frames give different radiance
    assert np.abs(rad[1] - rad[12]).max() > 1e-4 * rad[1].max()
    assert sorted(cache.cached_frames(str(tmp_path))) == [1, 7, 12]
    # no temporary files left behind
    leftovers = [n for _, _, fs in os.walk(tmp_path) for n in fs if n.startswith(".tmp-")]
    assert leftovers == []


def test_operator_bakes_the_range_and_shows_the_current_frame(demo, tmp_path):
    scene = demo
    scene.frame_set(2)
    r = bpy.ops.lucent.bake_sequence(frame_start=1, frame_end=3, cache_folder=str(tmp_path))
    assert r == {"FINISHED"}
    assert cache.cached_frames(str(tmp_path)) == [1, 2, 3]
    assert scene.frame_current == 2
    ob = bpy.data.objects["Suzanne"]
    assert "lucent_radiance" not in ob.data.attributes  # written on the evaluated geometry
    me = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    attr = me.attributes.get("lucent_radiance")
    assert attr is not None
    got = np.empty(len(me.vertices) * 4, np.float32)
    attr.data.foreach_get("color", got)
    want, status = cache.lookup(str(tmp_path), "Suzanne", 2)
    assert status == "hit"
    np.testing.assert_allclose(got.reshape(-1, 4)[:, :3], want, rtol=0, atol=0)


def test_invoke_in_background_runs_execute(demo, tmp_path):
    # In -b INVOKE_DEFAULT runs execute(): the same steps, synchronously.
    r = bpy.ops.lucent.bake_sequence("INVOKE_DEFAULT", frame_start=4, frame_end=5, cache_folder=str(tmp_path))
    assert r == {"FINISHED"} and cache.cached_frames(str(tmp_path)) == [4, 5]


def test_cancel_inside_the_engine_leaves_earlier_frames_and_no_partial_frame(demo, tmp_path):
    scene = demo
    scene.frame_set(3)
    job = sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=str(tmp_path)).prepare()
    job.step()
    job.cancel_requested = True  # what Esc sets: the engine's progress callback returns True
    with pytest.raises(sequence.JobError) as e:
        job.step()
    assert e.value.code == sequence.EXIT_CANCELLED
    job.cancel()
    assert cache.cached_frames(str(tmp_path)) == [1]
    assert cache.object_files(str(tmp_path), "Suzanne", 2) == []
    assert scene.frame_current == 3
    assert scene.lucent.live_preview is False  # restored as it was


def test_a_failing_frame_is_not_cached_and_frames_before_it_are(demo, tmp_path):
    calls = []

    def baker(job, settings, progress=None):
        calls.append(job.object)
        if len(calls) == 2:
            raise RuntimeError("disk on fire")
        return bridge.bake(job, settings, progress)

    job = sequence.SequenceJob(bpy.context, [1, 2, 3], cache_root=str(tmp_path), baker=baker).prepare()
    with pytest.raises(sequence.JobError) as e:
        job.run()
    assert e.value.code == sequence.EXIT_BAKE and "disk on fire" in str(e.value)
    assert cache.cached_frames(str(tmp_path)) == [1]


def test_rebake_reuses_frames_whose_inputs_did_not_change(demo, tmp_path):
    sequence.SequenceJob(bpy.context, [1, 2], cache_root=str(tmp_path)).prepare().run()
    job = sequence.SequenceJob(bpy.context, [1, 2], cache_root=str(tmp_path)).prepare()
    job.run()
    assert [r["objects"]["Suzanne"]["status"] for r in job.records] == ["reused", "reused"]
    bpy.data.objects["Back Sun"].data.energy *= 2.0  # a changed input makes the cache stale
    job = sequence.SequenceJob(bpy.context, [1, 2], cache_root=str(tmp_path)).prepare()
    job.run()
    assert [r["objects"]["Suzanne"]["status"] for r in job.records] == ["baked", "baked"]


def test_prepare_refuses_bad_jobs_before_baking(demo, tmp_path):
    scene = demo
    def code(**kw):
        with pytest.raises(sequence.JobError) as e:
            sequence.SequenceJob(bpy.context, kw.pop("frames", [1]), cache_root=kw.pop("root", str(tmp_path)),
                                 **kw).prepare()
        return e.value.code

    assert code(objects=["Nope"]) == sequence.EXIT_NO_OBJECTS
    assert code(overrides={"resolution": 3}) == sequence.EXIT_USAGE
    assert code(overrides={"backend": "tpu"}) == sequence.EXIT_USAGE
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert code(root=str(blocker / "cache")) == sequence.EXIT_UNWRITABLE
    for ob in [o for o in scene.objects if o.type == "LIGHT"]:
        ob.hide_render = True
    if scene.world is not None:  # with no lamp, a world lights the objects (gather.scene_lights)
        sequence.SequenceJob(bpy.context, [1], cache_root=str(tmp_path)).prepare()
    scene.world = None
    assert code() == sequence.EXIT_NO_LIGHTS
    bpy.data.objects["Suzanne"].lucent.enabled = False
    assert code() == sequence.EXIT_NO_OBJECTS
    assert cache.cached_frames(str(tmp_path)) == []


def test_frame_ranges_and_chunks():
    assert sequence.parse_frames("1-4,10") == [1, 2, 3, 4, 10]
    frames = sequence.parse_frames("1-24")
    parts = [sequence.chunk_frames(frames, f"{k}/4") for k in range(1, 5)]
    assert parts[1] == list(range(7, 13))
    assert sum(parts, []) == frames
    assert sum((sequence.chunk_frames(list(range(1, 11)), f"{k}/3") for k in (1, 2, 3)), []) == list(range(1, 11))
    for bad in ("5-1", "a-b", ""):
        with pytest.raises(sequence.JobError):
            sequence.parse_frames(bad)
    for bad in ("0/4", "5/4", "x"):
        with pytest.raises(sequence.JobError):
            sequence.chunk_frames(frames, bad)
