"""Live preview: frame_change_post and depsgraph_update_post rebake the enabled objects whose inputs
changed.

step() is the whole logic and is called directly by tests (in -b there are no timers). It
  * never re-enters: our own attribute write triggers another depsgraph update, which arrives
    while or after we run; the busy flag drops it while we run, and the input hash (evaluated
    vertices, lights, media, settings) makes the one after a no-op;
  * skips objects whose inputs did not change since their last bake;
  * debounces edits: a depsgraph update within `debounce` seconds of the last bake only schedules
    a timer (the UI runs it; tests pass now= to step past it).
Frame changes bake at once, so playback shows each frame."""

import time

import bpy
from bpy.app.handlers import persistent

from . import bridge, contract, gather, pipeline, playback, preferences, writeback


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
    if scene.lucent.live_preview and not playback.served_from_cache(scene):
        _guarded(scene, depsgraph, 'frame')


@persistent
def on_load_pre(*_args):
    # The engine's kept memory (bridge.release_workspaces) belongs to the file being closed.
    bridge.release_workspaces()


@persistent
def on_depsgraph_update_post(scene, depsgraph=None):
    if state.busy or not scene.lucent.live_preview:
        return
    _guarded(scene, depsgraph, 'update')


HANDLERS = (
    (bpy.app.handlers.frame_change_post, on_frame_change_post),
    (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update_post),
    (bpy.app.handlers.load_pre, on_load_pre),
)


def live_preview_changed(scene, on):
    """Scene.lucent.live_preview's update: the preview shader on the enabled objects, the interface
    lock (handlers run on the render thread: docs of bpy.app.handlers, "Note on Altering Data")."""
    if scene is None:
        return
    if on:
        scene.render.use_lock_interface = True
        for ob in gather.enabled_objects(scene):
            writeback.preview_enable(ob, scene.lucent.intensity, pipeline.preview_surface(scene))
        state.hashes.clear()
    else:
        for ob in gather.enabled_objects(scene):
            writeback.preview_disable(ob)
        writeback.remove_preview_group()
        bridge.release_workspaces()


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
    bridge.release_workspaces()
