"""Issue 13: the Cache panel, like a point cache's: its range, 'N frames cached, M stale', Delete
Bake, Bake All; baking refused with the reason while the file is unsaved (an absolute folder is
allowed); a stale frame reported and not shown as if it were current."""

import os

import bpy
import numpy as np
import pytest

from conftest import add_sphere, add_sun, translucent_material


def _scene_with_cache(scene, tmp_path, frames=(1, 3)):
    from lucent import playback, sequence
    ob = add_sphere(material=translucent_material())
    ob.lucent.enabled = True
    sun = add_sun()
    scene.frame_start, scene.frame_end = 1, 5
    root = str(tmp_path / 'cache')
    job = sequence.SequenceJob(bpy.context, range(frames[0], frames[1] + 1), cache_root=root).prepare()
    job.run()
    assert playback.scene_cache_dir(scene, bpy.context) == root
    return ob, sun, root


def test_panel_counts_and_states(scene, tmp_path):
    from lucent import cache, cache_status, panels
    ob, sun, root = _scene_with_cache(scene, tmp_path)
    s = cache_status.summary(scene)
    assert (s['range'], s['cached'], s['stale'], s['runs']) == ((1, 5), [1, 2, 3], [], [(1, 3)])
    assert panels.status_lines(s, 1)[0][0] == "3 frames cached, 0 stale (of 5 in 1-5)"
    # The panel's own range.
    scene.lucent.cache_use_scene_range = False
    scene.lucent.cache_frame_start, scene.lucent.cache_frame_end = 2, 4
    assert cache_status.summary(scene)['cached'] == [2, 3]
    scene.lucent.cache_use_scene_range = True
    # An edited light makes every cached frame stale; Check Cache finds them.
    sun.data.energy *= 2.0
    assert bpy.ops.lucent.cache_check() == {'FINISHED'}
    s = cache_status.summary(scene)
    assert s['stale'] == [1, 2, 3] and scene.frame_current == 1
    lines = [t for t, _ in panels.status_lines(s, 1)]
    assert lines[0] == "3 frames cached, 3 stale (of 5 in 1-5)"
    assert lines[-1].startswith("Frame 1 is stale") and ob.name in lines[-1]
    # Bake again: the manifests are new, so the findings are dropped; the frames hold again.
    assert bpy.ops.lucent.cache_bake() == {'FINISHED'}
    assert cache.cached_frames(root) == [1, 2, 3, 4, 5]
    assert bpy.ops.lucent.cache_check() == {'FINISHED'}
    assert cache_status.summary(scene)['stale'] == []
    # Delete Bake empties the range.
    assert bpy.ops.lucent.cache_delete() == {'FINISHED'}
    assert cache.cached_frames(root) == [] and not any(os.scandir(os.path.join(root, 'frames')))


def test_bake_all_bakes_every_frame_again(scene, tmp_path):
    from lucent import cache
    ob, sun, root = _scene_with_cache(scene, tmp_path)
    before = os.stat(cache.manifest_path(root, 2)).st_mtime_ns
    assert bpy.ops.lucent.cache_bake(rebake=True) == {'FINISHED'}
    assert cache.cached_frames(root) == [1, 2, 3, 4, 5]
    assert os.stat(cache.manifest_path(root, 2)).st_mtime_ns != before


def test_a_stale_frame_is_reported_and_not_shown(scene, tmp_path):
    from lucent import writeback
    ob, sun, root = _scene_with_cache(scene, tmp_path)
    scene.frame_set(2)
    assert writeback.read_radiance(ob).max() > 0.0  # a hit: the cached light is shown
    sun.data.energy *= 2.0
    scene.frame_set(3)
    assert 'stale' in ob.lucent.last_message and 'frame 3' in ob.lucent.last_message
    assert writeback.read_radiance(ob) is None  # not frame 2's light passed off as frame 3's


def test_a_stale_frame_per_pixel_shows_no_grid(scene, tmp_path):
    from lucent import volume_texture
    scene.lucent.surface = 'PIXEL'
    ob, sun, root = _scene_with_cache(scene, tmp_path)
    scene.frame_set(2)
    assert ob[volume_texture.PROP_VOXEL] > 0.0
    sun.data.energy *= 2.0
    scene.frame_set(3)
    assert 'stale' in ob.lucent.last_message
    assert ob[volume_texture.PROP_VOXEL] == 0.0  # the group shows no emission without a grid


def test_unsaved_file_refuses_to_bake_with_the_reason(lucent, tmp_path):
    from lucent import cache, cache_status
    bpy.ops.wm.read_homefile()
    assert bpy.data.filepath == ''
    scene = bpy.context.scene
    for ob in list(scene.objects):
        if ob.type == 'MESH':
            ob.lucent.enabled = True
    why = cache_status.refusal(bpy.context)
    assert why and 'Save the .blend first' in why
    # An operator's ERROR report reaches a script as RuntimeError; the artist sees it in the status bar.
    with pytest.raises(RuntimeError, match='Save the .blend first'):
        bpy.ops.lucent.bake_sequence(frame_start=1, frame_end=1)
    with pytest.raises(RuntimeError, match='Save the .blend first'):
        bpy.ops.lucent.cache_bake()
    assert cache.cached_frames(os.path.join(bpy.app.tempdir, 'lucent_cache')) == []
    # An explicit absolute folder is allowed.
    folder = str(tmp_path / 'abs')
    assert cache_status.refusal(bpy.context, folder) is None
    assert bpy.ops.lucent.bake_sequence(frame_start=1, frame_end=1, cache_folder=folder) == {'FINISHED'}
    assert cache.cached_frames(folder) == [1]
    # Saved: the default folder beside the .blend is fine.
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / 'saved.blend'))
    assert cache_status.refusal(bpy.context) is None


def test_timeline_bars(lucent):
    from lucent import cache_status, timeline
    runs = cache_status.runs([1, 2, 3, 7, 9, 10])
    assert runs == [(1, 3), (7, 7), (9, 10)]
    bars = timeline.bars(runs, [2], lambda f: 10.0 * f)
    assert bars[0] == (5.0, 35.0, timeline.CACHED) and bars[-1] == (15.0, 25.0, timeline.STALE)
    assert len(timeline._handle) == 1  # registered on the Timeline / Dope Sheet
    assert np.isfinite([b[0] for b in bars]).all()
