"""What the Cache panel says about a scene's sequence cache, like Blender's point caches: where it
may be written, which frames are cached, which of them were found stale, and the current frame.

Queries only: the file format and lookups are cache.py's and playback.py's (used read-only here);
the Bake and Delete Bake operators are operators.py's.

A frame is *stale* when its manifest names an enabled object with another input hash than the
object has now (an edited light, mesh or setting: cache.lookup's 'stale'). That can only be known
by evaluating the scene at the frame, so staleness is found where frames are visited: at every
frame change (check_current, from handlers.py's frame_change_post) and by Check Cache, which
visits the cache range. A stale frame is reported on the object and not shown as if it were
current: without the live preview its Lucent light is hidden until it is baked again."""

import os

import bpy

from . import cache, gather, pipeline, playback, preferences, volume_texture, writeback

# Statuses found per scene: {scene name: {frame: (manifest mtime_ns, {object: status})}}. A frame
# baked again gets a new manifest, whose new mtime drops the old finding.
_found = {}


def refusal(context, folder=""):
    """Why a sequence cannot be baked into folder (empty: the add-on preference, else
    //lucent_cache/), or None. A folder relative to the .blend needs a saved .blend: an unsaved
    file would put the cache in a temporary folder that is gone after a restart."""
    folder = folder or preferences.get(context).get("cache_dir") or playback.DEFAULT_FOLDER
    if folder.startswith("//") and not bpy.data.filepath:
        return (f"Save the .blend first: the cache goes to {folder} beside it (an unsaved file has no folder, "
                f"and a temporary one is gone after a restart), or give an absolute Cache Folder")
    return None


def cache_range(scene):
    """(start, end) of the Cache panel: the scene's frame range or its own Start and End."""
    s = scene.lucent
    if s.cache_use_scene_range:
        return scene.frame_start, scene.frame_end
    return s.cache_frame_start, max(s.cache_frame_start, s.cache_frame_end)


def runs(frames):
    """[(first, last)] contiguous runs of sorted frame numbers."""
    out = []
    for f in frames:
        if out and f == out[-1][1] + 1:
            out[-1][1] = f
        else:
            out.append([f, f])
    return [tuple(r) for r in out]


def _mtime(root, frame):
    try:
        return os.stat(cache.manifest_path(root, frame)).st_mtime_ns
    except OSError:
        return None


def record(scene, root, frame, statuses):
    if statuses:
        _found.setdefault(scene.name, {})[frame] = (_mtime(root, frame), dict(statuses))


def found(scene, root):
    """{frame: {object: status}} of the findings that still hold (the manifest is unchanged)."""
    kept = {f: st for f, (m, st) in _found.get(scene.name, {}).items() if m is not None and m == _mtime(root, f)}
    _found[scene.name] = {f: (_mtime(root, f), st) for f, st in kept.items()}
    return kept


def forget(scene=None):
    if scene is None:
        _found.clear()
    else:
        _found.pop(scene.name, None)


def summary(scene, context=None):
    """The Cache panel's numbers: {'root', 'range', 'cached' (frames with a manifest in range),
    'stale' (of those, found stale), 'runs' (cached runs), 'current' ({object: status} at the
    current frame, {} when not found)}."""
    root = playback.scene_cache_dir(scene, context or bpy.context)
    a, b = cache_range(scene)
    cached = [f for f in cache.cached_frames(root) if a <= f <= b]
    findings = found(scene, root)
    stale = [f for f in cached if any(v != "hit" for v in findings.get(f, {}).values())]
    return {"root": root, "range": (a, b), "cached": cached, "stale": stale, "runs": runs(cached),
            "current": findings.get(scene.frame_current, {})}


def frame_statuses(context, scene, depsgraph, root, frame):
    """{object: cache.lookup status} of every enabled object at frame against the cache (only the
    input hashes are gathered; nothing is written)."""
    obs = gather.enabled_objects(scene)
    if not obs:
        return {}
    jobs, fr = pipeline.gather_frame(scene, depsgraph, obs, for_render=True, prefs=preferences.get(context),
                                     overrides=playback.scene_overrides(scene), hash_only=True, writing=False)
    out = {name: "error" for name in fr.errors}
    for job in jobs:
        _, out[job.object] = cache.lookup(root, job.object, frame, key=playback.cache_key(job),
                                          num_points=job.num_points)
    return out


def check_current(scene, depsgraph=None):
    """frame_change_post: finds the current frame's cache status when the frame is cached, reports
    stale objects on them, and (without the live preview, which rebakes them) hides their Lucent
    light rather than show another frame's. Returns the names of the objects found stale."""
    if playback._state["busy"] or not playback.playback_enabled(scene):
        return []  # busy: the sequence bake is moving the frame (read-only use of playback's flag)
    root = playback.scene_cache_dir(scene, bpy.context)
    frame = scene.frame_current
    if cache.read_manifest(root, frame) is None:
        return []
    statuses = frame_statuses(bpy.context, scene, depsgraph or bpy.context.evaluated_depsgraph_get(), root, frame)
    record(scene, root, frame, statuses)
    stale = [name for name, st in statuses.items() if st not in ("hit", "missing")]
    for name in stale:
        ob = scene.objects[name]
        msg = (f"frame {frame}: the cache is {statuses[name]} (its inputs changed since the bake); "
               f"{'rebaking live' if scene.lucent.live_preview else 'not shown: Bake it again'}")
        if ob.lucent.last_message != msg:
            ob.lucent.last_message = msg
        if not scene.lucent.live_preview:
            _hide(scene, ob)
    return stale


def _hide(scene, ob):
    # Per vertex the attribute would hold the previous frame's light.
    if pipeline.per_pixel(scene):
        volume_texture.hide_grid(ob)
    else:
        writeback.remove_radiance(ob)


def check_range(context, scene, frames):
    """Visits frames (the live preview held off, the frame restored) so that check_current finds
    each one's status; returns summary()."""
    saved = scene.frame_current, scene.frame_subframe
    live = scene.lucent.live_preview
    scene.lucent["live_preview"] = False  # raw: its update would remove the preview
    try:
        for f in frames:
            scene.frame_set(f)  # frame_change_post runs check_current
    finally:
        scene.lucent["live_preview"] = live
        scene.frame_set(saved[0], subframe=saved[1])
    return summary(scene, context)
