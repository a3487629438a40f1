"""The live preview after Bake Sequence (surface per pixel, issue 10): an edit shows at once from an
in-memory image while the image sequence is kept; a frame whose cache still matches the scene
shows the sequence again, a stale one stays live; a saved file holds the sequence. Checked in
rendered pixels (Cycles) and in what the preview group reads."""

import os
import tempfile

import bpy
import numpy as np

from test_pixel_preview import _keyed_point_light, _render, _side_camera, _sphere, pixel  # noqa: F401


def _render_quiet(scene, name):
    """A render with the live preview's handlers held off (hiding the lights for the render is
    not an edit to bake)."""
    on = scene.lucent.live_preview
    scene.lucent["live_preview"] = False  # raw write: no update callback
    try:
        return _render(scene, 'CYCLES', name)
    finally:
        scene.lucent["live_preview"] = on


def _saved_group_image(blend):
    """The image the preview group of a saved file reads (appended from it, then removed)."""
    from lucent import volume_texture as vt
    before = set(bpy.data.node_groups)
    with bpy.data.libraries.load(blend, link=False) as (src, dst):
        dst.node_groups = [vt.GROUP]
    g = next(g for g in bpy.data.node_groups if g not in before)
    img = next(n.image for n in g.nodes if n.bl_idname == 'ShaderNodeTexImage')
    source, name = img.source, img.name
    bpy.data.node_groups.remove(g)
    if img.users == 0:
        bpy.data.images.remove(img)
    return source, name


def test_live_preview_after_bake_sequence_keeps_the_sequence(pixel):  # noqa: F811 (the imported fixture)
    from lucent import handlers, playback, preview_sequence, sequence
    from lucent import volume_texture as vt
    scene = pixel
    ob = _sphere('seq')
    light = _keyed_point_light(scene, (1, 3))
    _side_camera(scene, 0.1)
    tmp = tempfile.mkdtemp(prefix='lucent_live_seq_')
    job = sequence.SequenceJob(bpy.context, range(1, 4), cache_root=os.path.join(tmp, 'cache')).prepare()
    job.run()
    seq = preview_sequence.sequence_image()
    assert seq is not None and preview_sequence.sequence_shown()
    seq_path = seq.filepath
    scene.frame_set(2)
    baked2 = _render_quiet(scene, 'baked2')
    lit = baked2.max(-1) > 0.02 * baked2.max()
    assert lit.sum() > 100

    # An edit with the live preview on: the light moves closer; the preview shows it at once.
    scene.lucent.debounce = 0.0
    scene.lucent.live_preview = True
    light.location.y = -0.06
    assert handlers.step(scene, bpy.context.evaluated_depsgraph_get(), 'update', force=True) == 'baked'
    assert preview_sequence.live_shown()
    assert seq.source == 'SEQUENCE' and seq.filepath == seq_path  # the sequence is kept
    edited2 = _render_quiet(scene, 'edited2')
    brighter = float(edited2[lit].mean() / baked2[lit].mean())

    # A saved file holds the sequence, and the live view comes back after saving.
    blend = os.path.join(tmp, 'saved.blend')
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    assert preview_sequence.live_shown()
    source, _ = _saved_group_image(blend)
    assert source == 'SEQUENCE'

    # Frame 3 with the edit: its cache is stale, so the live preview bakes it and it stays live.
    scene.frame_set(3)
    report3 = dict(playback._state['last_report'])
    assert preview_sequence.live_shown() and report3 and all(v == 'stale' for v in report3.values()), report3

    # The edit undone: frame 2's cache matches again, and the sequence (with its keyed placement) shows.
    light.location.y = -0.08
    scene.frame_set(2)
    report2 = dict(playback._state['last_report'])
    assert preview_sequence.sequence_shown() and all(v == 'hit' for v in report2.values()), report2
    assert playback.served_from_cache(scene)
    assert not any(fc.mute for fc in ob.animation_data.action.fcurves if fc.data_path.startswith('["lucent_grid_'))
    again2 = _render_quiet(scene, 'again2')
    back = float(np.abs(again2 - baked2)[lit].mean() / baked2[lit].mean())
    print(f'RESULT live after sequence: edited / baked frame 2 = {brighter:.3f}; frame 3 {report3}; '
          f'restored frame 2 rel-L1 vs baked {back:.2e} over {int(lit.sum())} px; file image {vt.IMAGE}')
    assert brighter > 1.2
    assert back < 1e-3
    scene.lucent.live_preview = False
    del scene[playback.SCENE_KEY]  # later tests in this Blender must not find this cache
