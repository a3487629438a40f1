"""Live preview: frame_change_post and depsgraph_update_post rebake the enabled objects whose inputs
changed.

step() is the whole logic and is called directly by tests (in -b there are no timers). It
  * never re-enters: our own attribute write triggers another depsgraph update, which arrives
    while or after we run; the busy flag drops it while we run, and the input hash (evaluated
    vertices, lights, media, settings) makes the one after a no-op;
  * skips objects whose inputs did not change since their last bake;
  * debounces edits: a depsgraph update within `debounce` seconds of the last bake only schedules
    a timer (the UI runs it; tests pass now= to step past it).
Frame changes bake at once, so playback shows each frame.

The preview's switches (live_preview_changed, preview_settings_changed, object_enabled_changed)
are the update callbacks of properties.py: each leaves Blender as it found it when switched back.
load_post migrates files saved with an older layout of Lucent's data (migrate)."""

import json
import time

import bpy
from bpy.app.handlers import persistent

from . import bridge, cache_status, contract, gather, material_outputs, pipeline, playback, preferences, writeback

# The layout of Lucent's data in a .blend; migrate() brings older files up to it.
# 0: lower-case backend and model identifiers, the preview inline before the material's output.
# 1: upper-case identifiers, the preview on Lucent's own outputs (material_outputs.py).
DATA_VERSION = 1
# Scene custom property: render.use_lock_interface as it was before Live Preview turned it on.
KEY_LOCK = 'lucent_lock_interface_was'
# Scene custom property: the objects whose preview Live Preview added (it removes only those).
KEY_ADDED = 'lucent_live_preview_added'


class _State:
    busy = False
    last_bake = 0.0          # perf_counter of the last bake
    hashes = {}              # object name -> input hash of its last written result
    timer_pending = False
    timer = None             # the pending debounce timer function, so unregister can remove it
    log = []                 # (reason, status) of recent steps, for tests and the UI
    stats = {'baked': 0, 'skipped': 0, 'busy': 0, 'debounced': 0}


state = _State()


def reset():
    state.timer = None
    state.busy = False
    state.last_bake = 0.0
    state.hashes = {}
    state.timer_pending = False
    state.log = []
    state.stats = {'baked': 0, 'skipped': 0, 'busy': 0, 'debounced': 0}


def _log(reason, status):
    state.log.append((reason, status))
    del state.log[:-64]
    state.stats[status] = state.stats.get(status, 0) + 1
    return status


def step(scene, depsgraph, reason='update', now=None, force=False):
    """One live-preview step. Returns 'baked', 'skipped' (nothing changed / nothing enabled),
    'busy' (re-entered), 'debounced' (too soon after the last bake; a timer will retry), or
    'failed'."""
    if state.busy:
        return _log(reason, 'busy')
    now_given = now is not None
    now = now if now_given else time.perf_counter()
    if (not force and reason == 'update' and scene.lucent.debounce > 0.0
            and now - state.last_bake < scene.lucent.debounce):
        _schedule(scene)
        return _log(reason, 'debounced')
    state.busy = True
    try:
        objects = [o for o in gather.enabled_objects(scene) if o.mode != 'EDIT']
        if not objects:
            return _log(reason, 'skipped')
        prefs = preferences.get()
        draft = reason == 'frame' and scene.lucent.playback_draft and _playing()
        try:
            fr = pipeline.bake_frame(scene, depsgraph, objects, prefs=prefs,
                                     overrides=contract.PRESETS['DRAFT'] if draft else None,
                                     known_hashes=None if force else state.hashes)
        except gather.GatherError as e:
            scene.lucent.last_message = str(e)
            return _log(reason, 'failed')
        except bridge.Cancelled:
            return _log(reason, 'failed')
        if not fr.changed:
            return _log(reason, 'skipped')  # every job came back unchanged
        for name, job in fr.jobs.items():
            if fr.status.get(name) == 'baked':
                state.hashes[name] = job.hash
        state.last_bake = now if now_given else time.perf_counter()
        return _log(reason, 'baked' if fr.baked else 'failed')
    finally:
        state.busy = False


def _playing():
    screen = getattr(bpy.context, 'screen', None)
    return bool(screen is not None and screen.is_animation_playing)


def _schedule(scene):
    if state.timer_pending or bpy.app.background:
        return
    state.timer_pending = True
    name = scene.name

    def fire():
        state.timer_pending = False
        state.timer = None
        sc = bpy.data.scenes.get(name)
        if sc is not None and getattr(sc, 'lucent', None) is not None and sc.lucent.live_preview:
            # 'timer' is not debounced: it is the debounced update itself.
            _guarded(sc, None, 'timer')
        return None

    state.timer = fire
    bpy.app.timers.register(fire, first_interval=max(scene.lucent.debounce, 0.01))


def _guarded(scene, depsgraph, reason):
    # A handler must not raise into Blender's frame change or redraw: report once per message.
    try:
        step(scene, depsgraph or bpy.context.evaluated_depsgraph_get(), reason=reason)
    except Exception as e:  # noqa: BLE001
        msg = f"live preview failed: {type(e).__name__}: {e}"
        if scene.lucent.last_message != msg:
            print(f"lucent: {msg}")
            scene.lucent.last_message = msg
        _log(reason, 'failed')


@persistent
def on_frame_change_post(scene, depsgraph=None):
    # Cache playback's handler is registered first (__init__.register), so a frame it served
    # entirely from the cache is not baked again here.
    try:
        stale = cache_status.check_current(scene, depsgraph)
    except Exception as e:  # noqa: BLE001 - never raise into Blender's frame change
        stale = []
        print(f"lucent: cache check failed at frame {scene.frame_current}: {e}")
    if scene.lucent.live_preview and (stale or not playback.served_from_cache(scene)):
        _guarded(scene, depsgraph, 'frame')


@persistent
def on_depsgraph_update_post(scene, depsgraph=None):
    if state.busy or not scene.lucent.live_preview:
        return
    _guarded(scene, depsgraph, 'update')


def show_preview(scene, ob):
    """The preview on ob's materials with the scene's intensity, surface and Cycles setting."""
    s = scene.lucent
    return writeback.preview_enable(ob, s.intensity, pipeline.preview_surface(scene), s.cycles)


def _previewed(scene):
    """The scene's mesh objects that show the preview on at least one material."""
    return [ob for ob in scene.objects if ob.type == 'MESH'
            and any(writeback.material_has_preview(slot.material) for slot in ob.material_slots)]


def live_preview_changed(scene, on):
    """Scene.lucent.live_preview's update: the preview shader on the enabled objects, the interface
    lock (handlers run on the render thread: docs of bpy.app.handlers, "Note on Altering Data").
    Off gives back what on changed: the lock as it was, the preview removed where on added it."""
    if scene is None:
        return
    if on:
        if KEY_LOCK not in scene:
            scene[KEY_LOCK] = bool(scene.render.use_lock_interface)
        scene.render.use_lock_interface = True
        added = [ob.name for ob in gather.lucent_objects(scene) if show_preview(scene, ob)]
        scene[KEY_ADDED] = sorted(set(scene.get(KEY_ADDED, [])) | set(added))
        state.hashes.clear()
    else:
        if KEY_LOCK in scene:
            scene.render.use_lock_interface = bool(scene[KEY_LOCK])
            del scene[KEY_LOCK]
        for name in scene.get(KEY_ADDED, []):
            ob = scene.objects.get(name)
            if ob is not None:
                writeback.preview_disable(ob)
        scene.pop(KEY_ADDED, None)
        writeback.remove_preview_group()


def preview_settings_changed(scene):
    """Preview Intensity, Surface or Lucent in Cycles changed: every material that shows the
    preview follows at once (no Preview On needed)."""
    if scene is None:
        return
    for ob in _previewed(scene):
        show_preview(scene, ob)


def object_enabled_changed(ob, scene=None):
    """Object.lucent.enabled's update: on installs the preview (it shows nothing until a bake),
    off removes it and the material it added, leaving the materials as they were."""
    if ob is None or ob.type != 'MESH':
        return
    scene = scene if scene is not None and ob.name in scene.objects else next(iter(ob.users_scene), None)
    if ob.lucent.enabled and scene is not None:
        show_preview(scene, ob)
    elif not ob.lucent.enabled:
        writeback.preview_disable(ob)
        writeback.remove_preview_group()


def migrate(scene):
    """Brings scene's Lucent data from an older DATA_VERSION up to this one.
    Returns the notes of what changed. The enum choices need nothing (stored by index); the cache
    overrides the CLI saved spell backend and model in lower case, and the preview sat inline
    before the material's own output (Cycles counted it twice): it moves to Lucent's outputs."""
    s = scene.lucent
    notes = []
    if s.data_version >= DATA_VERSION:
        return notes
    over = playback.scene_overrides(scene)
    upper = {k: v.upper() if k in ('backend', 'model') and isinstance(v, str) else v for k, v in over.items()}
    if upper != over:
        scene[playback.OVERRIDES_KEY] = json.dumps(upper, sort_keys=True)
        notes.append("cache overrides in upper case")
    for ob in _previewed(scene):
        inline = [slot.material for slot in ob.material_slots if writeback.material_has_preview(slot.material)
                  and material_outputs.OUTPUTS['EEVEE'] not in slot.material.node_tree.nodes]
        if inline:
            for m in inline:
                material_outputs.uninstall(m)
            show_preview(scene, ob)
            notes.append(f"'{ob.name}': the preview moved to Lucent's own outputs")
    s.data_version = DATA_VERSION
    return notes


@persistent
def on_load_post(*_args):
    """load_post, and save_pre so that a file saved now carries the stamp."""
    for scene in bpy.data.scenes:
        if getattr(scene, 'lucent', None) is None:
            continue
        try:
            for note in migrate(scene):
                print(f"lucent: {scene.name}: {note}")
        except Exception as e:  # noqa: BLE001 - a file must open even if its migration fails
            print(f"lucent: {scene.name}: could not migrate Lucent's data: {e}")


HANDLERS = (
    (bpy.app.handlers.frame_change_post, on_frame_change_post),
    (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update_post),
    (bpy.app.handlers.load_post, on_load_post),
    (bpy.app.handlers.save_pre, on_load_post),
)


def register():
    for handlers, fn in HANDLERS:
        # Remove stale copies (e.g. from a reload) by name before adding ours.
        for h in [h for h in handlers if getattr(h, '__name__', '') == fn.__name__
                  and getattr(h, '__module__', '') == fn.__module__]:
            handlers.remove(h)
        handlers.append(fn)


def unregister():
    if state.timer is not None and bpy.app.timers.is_registered(state.timer):
        bpy.app.timers.unregister(state.timer)
    for handlers, fn in HANDLERS:
        for h in [h for h in handlers if getattr(h, '__name__', '') == fn.__name__
                  and getattr(h, '__module__', '') == fn.__module__]:
            handlers.remove(h)
    reset()
