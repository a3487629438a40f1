"""Cache playback inside Blender: where a scene's caches are, their keys, and frame_change_post
writing cached radiance through the frame pipeline's write-back (pipeline.write_back).

The file format is cache.py's (no bpy); this module is the Blender side of it."""

import json
import os
import tempfile

import bpy
import numpy as np

from . import bridge, cache, gather, pipeline, preferences, preview_sequence, volume_texture

DEFAULT_FOLDER = "//lucent_cache/"
SCENE_KEY = "lucent_cache_dir"
OVERRIDES_KEY = "lucent_cache_overrides"

# Set by the sequence bake while it moves the frame; frame_change_post reads it.
_state = {"busy": False, "last_report": {}, "frame": None, "checked": None}


def cache_dir(context, override=None):
    """The absolute cache folder: override, else the add-on preference (cache_dir), else
    //lucent_cache/ next to the .blend (a temporary folder while the .blend is unsaved)."""
    folder = override or preferences.get(context).get("cache_dir") or DEFAULT_FOLDER
    if folder.startswith("//") and not bpy.data.filepath:
        # An unsaved file has no folder for '//': use the session's temporary folder.
        return os.path.join(bpy.app.tempdir or tempfile.gettempdir(), "lucent_cache")
    return os.path.abspath(bpy.path.abspath(folder))


def scene_cache_dir(scene, context):
    """The folder the scene's last sequence bake wrote (a custom property saved with the .blend,
    so playback finds it after reloading), else cache_dir()."""
    folder = scene.get(SCENE_KEY) if scene is not None else None
    if folder:
        return os.path.abspath(bpy.path.abspath(folder))
    return cache_dir(context)


def remember(scene, root, overrides=None):
    """Records root as the scene's cache folder (relative to the .blend where it is beside it) and
    the settings overrides the bake used (the CLI's --resolution, --backend), so playback computes
    the same keys."""
    scene[OVERRIDES_KEY] = json.dumps({k: v for k, v in (overrides or {}).items() if v is not None}, sort_keys=True)
    path = root
    if bpy.data.filepath:
        try:
            rel = bpy.path.relpath(root)
            if not rel.startswith("//.."):
                path = rel
        except ValueError:
            pass
    scene[SCENE_KEY] = path


def scene_overrides(scene):
    try:
        value = json.loads(scene.get(OVERRIDES_KEY, "{}"))
        return value if isinstance(value, dict) else {}
    except (TypeError, ValueError):
        return {}


def cache_key(job):
    """The cache key of one object's bake: its input hash (gather.input_hash: geometry, lights,
    media, medium source, settings) salted with the engine's version and the cache format."""
    ok, version = bridge.available()
    return cache.input_hash(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32),
                            {"gather": job.hash, "engine": version if ok else "?"})


def apply_cache(context, scene, depsgraph, root, frame, objects=None):
    """Writes the cached radiance of frame onto each object; returns {object name: status}.

    status is cache.lookup's ('hit', 'stale', 'topology', 'missing', 'corrupt'), 'mismatch' when
    the attribute could not be written, or 'error: ...' when the object cannot be gathered.
    Only the input hashes are gathered (no medium, no sample points)."""
    obs = objects if objects is not None else gather.enabled_objects(scene)
    if not obs:
        return {}
    jobs, fr = pipeline.gather_frame(scene, depsgraph, obs, for_render=True, prefs=preferences.get(context),
                                     overrides=scene_overrides(scene), hash_only=True, writing=False)
    report = {name: f"error: {err}" for name, err in fr.errors.items()}
    for job in jobs:
        rad, status = cache.lookup(root, job.object, frame, key=cache_key(job), num_points=job.num_points)
        report[job.object] = status
        if status == "hit":
            fr.results[job.object] = {"radiance": rad}
    pipeline.write_back(scene, fr)
    for name in fr.results:
        if fr.status.get(name) == "failed":
            report[name] = "mismatch"
    return report


def sequence_check(context, scene, depsgraph, root, frame):
    """Per pixel: {object name: 'hit' | cache.lookup's status | 'missing'}, 'hit' where the frame's
    atlas file exists, the object has its placement and its cache entry matches its inputs. Shows
    the image sequence (preview_sequence.show_sequence) when every object hits, or when the frame
    moved with the live preview off (nothing else would update the view, and a live atlas shown
    is another frame's); otherwise the live preview bakes, or a live atlas of this frame stays."""
    report = volume_texture.sequence_report(gather.enabled_objects(scene), frame)
    if not report:
        return {}
    try:
        jobs, fr = pipeline.gather_frame(scene, depsgraph, [scene.objects[n] for n in report], for_render=True,
                                         prefs=preferences.get(context), overrides=scene_overrides(scene),
                                         hash_only=True, writing=False)
    except gather.NoLightsError as e:  # e.g. lights hidden for a render: no key to check against
        jobs, fr = [], pipeline.FrameResult()
        fr.errors = dict.fromkeys(report, str(e))
    report.update({name: f"error: {err}" for name, err in fr.errors.items()})
    for job in jobs:
        if report[job.object] == "hit":
            _, status = cache.lookup(root, job.object, frame, key=cache_key(job), num_points=job.num_points)
            report[job.object] = status
    moved = _state["checked"] != frame
    _state["checked"] = frame
    if all(v == "hit" for v in report.values()) or (moved and not scene.lucent.live_preview):
        preview_sequence.show_sequence(scene)
    return report


def playback_enabled(scene):
    settings = getattr(scene, "lucent", None)
    return bool(getattr(settings, "use_cache", True))


def served_from_cache(scene):
    """True when playback has just written every enabled object's radiance for the current frame
    from the cache, so the live preview has nothing to recompute."""
    report = _state["last_report"]
    return (_state["frame"] == scene.frame_current and bool(report)
            and all(status == "hit" for status in report.values()))


@bpy.app.handlers.persistent
def lucent_cache_playback(scene, depsgraph=None):
    """frame_change_post: writes cached radiance for the new frame onto every object the frame's
    manifest names.

    Runs after the depsgraph is evaluated for the frame, so the key is computed from the same
    evaluated inputs the bake hashed: a stale entry (edited mesh, light or settings) is not used.
    Nothing is recomputed; objects whose cache misses are left to the live preview. Per pixel the
    baked grid plays as an image sequence by itself (volume_texture.use_sequence): nothing is
    written; the sequence is shown where every object's cache entry still matches its inputs (or
    the live preview is off), and the report says which objects it shows (sequence_check)."""
    if _state["busy"] or not playback_enabled(scene):
        return
    try:
        root = scene_cache_dir(scene, bpy.context)
    except Exception:  # noqa: BLE001 - a handler must never raise into Blender's frame change
        return
    frame = scene.frame_current
    if cache.read_manifest(root, frame) is None and not pipeline.per_pixel(scene):
        return
    _state["busy"] = True
    _state["frame"] = frame
    try:
        depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
        if pipeline.per_pixel(scene):
            _state["last_report"] = sequence_check(bpy.context, scene, depsgraph, root, frame)
        else:
            _state["last_report"] = apply_cache(bpy.context, scene, depsgraph, root, frame)
    except Exception as e:  # noqa: BLE001 - a handler must never raise into Blender's frame change
        _state["last_report"] = {"error": str(e)}
        print(f"lucent: cache playback failed at frame {frame}: {e}")
    finally:
        _state["busy"] = False


def register():
    preview_sequence.register()
    handlers = bpy.app.handlers.frame_change_post
    for h in [h for h in handlers if getattr(h, "__name__", "") == lucent_cache_playback.__name__]:
        handlers.remove(h)  # a stale copy from a reload
    handlers.append(lucent_cache_playback)


def unregister():
    handlers = bpy.app.handlers.frame_change_post
    for h in [h for h in handlers if getattr(h, "__name__", "") == lucent_cache_playback.__name__]:
        handlers.remove(h)
    preview_sequence.unregister()
