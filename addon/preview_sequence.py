"""The live preview next to a baked image sequence (surface per pixel, issue 10).

After Bake Sequence the 'Lucent Preview Grid' group reads the atlas IMAGE as an OpenEXR image
sequence, with each object's placement keyed per frame. An edit must show at once without losing
that sequence, and the cache stays the source of truth:

  * an edit (the live preview's bake) uploads into a second, in-memory image LIVE_IMAGE and points
    the group at it (show_live); the keyed placement curves are muted so the live placement holds.
    The sequence image and its files are left as they are.
  * on a frame change, playback.py checks the frame's cache against the scene's inputs: where every
    object's entry still matches (its input hash), the sequence is shown again (show_sequence:
    the group back on IMAGE, the curves unmuted and evaluated at the frame); where one is stale the
    live preview bakes the frame and it stays live.
  * a saved file always holds the sequence (save_pre shows it, save_post puts the live view back),
    so a Blender without the add-on plays the baked frames, not the last edit.
"""

import bpy

from . import volume_texture

LIVE_IMAGE = 'Lucent Radiance Live'
_CURVES = '["lucent_grid_'  # the data paths of the placement properties' F-curves


def _image_nodes():
    g = bpy.data.node_groups.get(volume_texture.GROUP)
    return [n for n in g.nodes if n.bl_idname == 'ShaderNodeTexImage'] if g is not None else []


def shown_image():
    """The image the preview group reads now, or None before the group exists."""
    nodes = _image_nodes()
    return nodes[0].image if nodes else None


def sequence_image():
    """The atlas image when Bake Sequence made it an image sequence, else None."""
    img = bpy.data.images.get(volume_texture.IMAGE)
    return img if img is not None and img.source == 'SEQUENCE' else None


def sequence_shown():
    seq = sequence_image()
    return seq is not None and shown_image() == seq


def live_shown():
    img = shown_image()
    return img is not None and img.name == LIVE_IMAGE


def upload_image():
    """Where the live preview uploads its atlas: LIVE_IMAGE while a sequence exists (so the
    sequence is kept), else None (volume_texture's own in-memory IMAGE)."""
    return volume_texture.atlas_image(LIVE_IMAGE) if sequence_image() is not None else None


def group_image():
    """The image the group should keep reading when the preview is (re)inserted: the live image
    while it is shown, else None (volume_texture.preview_group's default, IMAGE)."""
    return shown_image() if live_shown() else None


def _placement_curves(scene):
    for ob in scene.objects:
        action = ob.animation_data.action if ob.animation_data else None
        if action is not None:
            for fc in action.fcurves:
                if fc.data_path.startswith(_CURVES):
                    yield ob, fc


def show_live(scene):
    """The group reads LIVE_IMAGE; the keyed placement is muted so the live placement holds."""
    volume_texture.preview_group(volume_texture.atlas_image(LIVE_IMAGE))
    for _, fc in _placement_curves(scene):
        fc.mute = True


def show_sequence(scene):
    """The group reads the image sequence again and the placement follows its keys, evaluated at
    the current frame now (the frame's animation was evaluated while the curves were muted)."""
    seq = sequence_image()
    if seq is None:
        return
    volume_texture.preview_group(seq)
    frame = scene.frame_current + scene.frame_subframe
    for ob, fc in _placement_curves(scene):
        fc.mute = False
        key = fc.data_path[2:-2]  # '["name"]' -> name
        value = fc.evaluate(frame)
        if isinstance(ob.get(key), float):
            ob[key] = value
        elif key in ob:
            ob[key][fc.array_index] = value


_saved_live = set()  # scenes whose live view save_pre replaced, for save_post


_saved_hidden = set()  # objects whose stale grid save_pre showed again (volume_texture.hide_grid), for save_post


@bpy.app.handlers.persistent
def lucent_sequence_on_save_pre(*_):
    _saved_live.clear()
    _saved_hidden.clear()
    if sequence_image() is None:
        return
    if live_shown():
        for scene in bpy.data.scenes:
            _saved_live.add(scene.name)
            show_sequence(scene)
        return
    # A stale frame hidden in this session (its voxel-size curve muted) is saved with its keys
    # live: a Blender without the add-on has nothing to judge staleness by, and plays the sequence.
    for scene in bpy.data.scenes:
        hidden = {ob.name for ob, fc in _placement_curves(scene) if fc.mute}
        if hidden:
            _saved_hidden.update(hidden)
            show_sequence(scene)


@bpy.app.handlers.persistent
def lucent_live_on_save_post(*_):
    for name in list(_saved_live):
        scene = bpy.data.scenes.get(name)
        if scene is not None:
            show_live(scene)
    _saved_live.clear()
    for name in list(_saved_hidden):
        ob = bpy.data.objects.get(name)
        if ob is not None:
            volume_texture.hide_grid(ob)
    _saved_hidden.clear()


HANDLERS = (
    (bpy.app.handlers.save_pre, lucent_sequence_on_save_pre),
    (bpy.app.handlers.save_post, lucent_live_on_save_post),
)


def register():
    for handlers, fn in HANDLERS:
        for h in [h for h in handlers if getattr(h, '__name__', '') == fn.__name__]:
            handlers.remove(h)  # a stale copy from a reload
        handlers.append(fn)


def unregister():
    for handlers, fn in HANDLERS:
        for h in [h for h in handlers if getattr(h, '__name__', '') == fn.__name__]:
            handlers.remove(h)
