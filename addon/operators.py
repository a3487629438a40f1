"""Operators: bake the current frame, switch the preview shader on and off, and the Cache panel's
Bake, Bake All, Delete Bake and Check Cache (the sequence bake itself is sequence.py's).

The frame's work is pipeline.py's (gather -> engine -> write-back); the classes here check the
context, report, run the engine on a worker thread when invoked and handle Esc. A bake shows its
result: the baked objects get the preview if they did not have it. Every operator that edits data
has UNDO."""

import os

import threading

import bpy
from bpy.props import BoolProperty

from . import bridge, cache, cache_status, contract, gather, handlers, pipeline, playback, preferences, \
    sequence, volume_texture, writeback


def make_single_user(objects):
    """Gives every enabled object but the first user of a shared mesh its own copy of the mesh
    (what Object > Relation > Make Single User > Object Data does). Returns the names of the
    objects that got a copy."""
    changed = []
    for name in pipeline.shared_mesh_owners(objects):
        ob = bpy.data.objects[name]
        ob.data = ob.data.copy()
        changed.append(name)
    return changed


def _report_frame(op, fr, scene):
    for m in fr.messages:
        op.report({'WARNING'}, m)
    failed = [k for k, v in fr.status.items() if v == 'failed']
    for name in fr.baked:  # a bake shows its result
        handlers.show_preview(scene, scene.objects[name])
    if fr.baked:
        op.report({'INFO'}, f"Lucent: baked {', '.join(fr.baked)} ({fr.times['total']:.0f} ms)")
    if failed and not fr.baked:
        op.report({'ERROR'}, f"Lucent: nothing baked ({', '.join(failed)} failed)")
        return {'CANCELLED'}
    return {'FINISHED'}


class LUCENT_OT_bake_frame(bpy.types.Operator):
    """Bake Lucent translucency for the current frame on every enabled mesh (Esc cancels)"""
    bl_idname = "lucent.bake_frame"
    bl_label = "Bake Frame"
    bl_options = {'REGISTER', 'UNDO'}

    make_single_user: BoolProperty(
        name="Make Single User", description="Give linked duplicates their own copy of the mesh first, so each "
                                             "gets its own result (otherwise only one user of a shared mesh is baked)",
        default=False)

    _thread = None
    _timer = None

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            return False
        if context.mode not in ('OBJECT', 'POSE', 'PAINT_VERTEX', 'PAINT_WEIGHT'):
            cls.poll_message_set("Switch to Object Mode to bake")
            return False
        return True

    def execute(self, context):
        # Synchronous path: scripts, -b, and INVOKE_DEFAULT in background mode.
        scene = context.scene
        if self.make_single_user:
            make_single_user(gather.enabled_objects(scene))
        try:
            fr = pipeline.bake_frame(scene, context.evaluated_depsgraph_get(), prefs=preferences.get(context))
        except bridge.Cancelled:
            self.report({'WARNING'}, "Lucent: bake cancelled; nothing was changed")
            return {'CANCELLED'}
        except (gather.GatherError, contract.ContractError, bridge.BridgeError) as e:
            scene.lucent.last_message = str(e)
            self.report({'ERROR'}, f"Lucent: {e}")
            return {'CANCELLED'}
        if not fr.status:
            self.report({'WARNING'}, "Lucent: no mesh has Lucent enabled (Object properties > Lucent)")
            return {'CANCELLED'}
        return _report_frame(self, fr, scene)

    def invoke(self, context, event):
        # Interactive path: gather here, run the engine on a worker thread, poll for Esc in modal().
        scene = context.scene
        if self.make_single_user:
            make_single_user(gather.enabled_objects(scene))
        try:
            self._steps = pipeline.frame(scene, context.evaluated_depsgraph_get(), prefs=preferences.get(context))
            self._engine = next(self._steps)
        except gather.GatherError as e:
            self.report({'ERROR'}, f"Lucent: {e}")
            return {'CANCELLED'}
        if not self._engine.jobs:
            fr = self._engine.fr
            return _report_frame(self, pipeline.finish(self._steps), scene) if fr.status else self.execute(context)
        self._cancel = False
        self._progress = 0.0
        self._error = None

        def progress(f):
            self._progress = f
            return self._cancel

        def work():
            try:
                self._engine(progress)
            except BaseException as e:  # Cancelled or anything unexpected: reported on the main thread
                self._error = e

        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._thread = threading.Thread(target=work, name="lucent-bake", daemon=True)
        self._thread.start()
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        wm = context.window_manager
        if event.type == 'ESC':
            self._cancel = True  # the engine sees it at its next progress poll
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            # The interface stays usable: the worker only holds copies of the gathered arrays, and
            # a mesh whose vertex count changes meanwhile is reported instead of written.
            return {'PASS_THROUGH'}
        wm.progress_update(int(100 * self._progress))
        if context.workspace:
            context.workspace.status_text_set(f"Lucent: baking {100 * self._progress:.0f}% (Esc to cancel)")
        if self._thread.is_alive():
            return {'RUNNING_MODAL'}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace:
            context.workspace.status_text_set(None)
        if isinstance(self._error, bridge.Cancelled) or self._cancel:
            self.report({'WARNING'}, "Lucent: bake cancelled; nothing was changed")
            return {'CANCELLED'}
        if self._error is not None:
            self.report({'ERROR'}, f"Lucent: {self._error}")
            return {'CANCELLED'}
        return _report_frame(self, pipeline.finish(self._steps), context.scene)


def _preview_targets(context, all_enabled):
    """The mesh objects a preview operator acts on: every enabled one, or the active one."""
    obs = gather.enabled_objects(context.scene) if all_enabled else [context.object]
    return [o for o in obs if o is not None and o.type == 'MESH']


class LUCENT_OT_preview_enable(bpy.types.Operator):
    """Show the baked radiance as emission in the selected objects' materials (non-destructive)"""
    bl_idname = "lucent.preview_enable"
    bl_label = "Enable Preview Shader"
    bl_options = {'REGISTER', 'UNDO'}

    all_enabled: BoolProperty(name="All Enabled Objects", description="Every object with Lucent enabled, "
                              "not only the active one", default=False)

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        obs = _preview_targets(context, self.all_enabled)
        if not obs:
            self.report({'WARNING'}, "Lucent: no mesh object")
            return {'CANCELLED'}
        for ob in obs:
            handlers.show_preview(context.scene, ob)
        return {'FINISHED'}


class LUCENT_OT_preview_disable(bpy.types.Operator):
    """Remove the Lucent preview from the objects' materials and restore their original links"""
    bl_idname = "lucent.preview_disable"
    bl_label = "Disable Preview Shader"
    bl_options = {'REGISTER', 'UNDO'}

    all_enabled: BoolProperty(name="All Enabled Objects", description="Every object with Lucent enabled, "
                              "not only the active one", default=False)

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        for ob in _preview_targets(context, self.all_enabled):
            writeback.preview_disable(ob)
        writeback.remove_preview_group()
        return {'FINISHED'}


class LUCENT_OT_cache_bake(bpy.types.Operator):
    """Bake the Cache panel's frame range (frames whose cache still holds are reused)"""
    bl_idname = "lucent.cache_bake"
    bl_label = "Bake"
    bl_options = {'REGISTER', 'UNDO'}

    rebake: BoolProperty(name="Bake All", description="Delete the range's cache first and bake every frame again",
                         default=False)

    @classmethod
    def poll(cls, context):
        return LUCENT_OT_cache_delete.poll(context) and context.mode == 'OBJECT'

    def execute(self, context):
        scene = context.scene
        reason = cache_status.refusal(context, scene.get(playback.SCENE_KEY, ''))
        if reason:
            self.report({'ERROR'}, f"Lucent: {reason}")
            return {'CANCELLED'}
        a, b = cache_status.cache_range(scene)
        if self.rebake:
            delete_range(scene, context, range(a, b + 1))
        # Start and End given: the sequence bake starts at once (no dialog), modal where there is a window.
        try:
            r = bpy.ops.lucent.bake_sequence('INVOKE_DEFAULT', frame_start=a, frame_end=b,
                                             cache_folder=scene.get(playback.SCENE_KEY, ''))
        except RuntimeError as e:  # the sequence bake reported an error; say it here too
            self.report({'ERROR'}, str(e).removeprefix("Error: "))
            return {'CANCELLED'}
        return {'CANCELLED'} if 'CANCELLED' in r else {'FINISHED'}


def delete_range(scene, context, frames):
    """Removes the cache of frames (manifests first, cache.clear) and their grid textures; the
    preview stops playing a grid sequence from the folder. Returns the frames that were cached."""
    root = playback.scene_cache_dir(scene, context)
    frames = [f for f in frames if f in set(cache.cached_frames(root))]
    cache.clear(root, frames)
    for f in frames:
        try:
            os.unlink(sequence.grid_file(root, f))
        except OSError:
            pass
    img = bpy.data.images.get(volume_texture.IMAGE)
    if img is not None and img.source == 'SEQUENCE' and bpy.path.abspath(img.filepath).startswith(root):
        img.source = 'GENERATED'
        img.filepath = ''
    cache_status.forget(scene)
    return frames


class LUCENT_OT_cache_delete(bpy.types.Operator):
    """Delete the cache of the Cache panel's frame range from the cache folder"""
    bl_idname = "lucent.cache_delete"
    bl_label = "Delete Bake"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and getattr(context.scene, 'lucent', None) is not None

    def execute(self, context):
        a, b = cache_status.cache_range(context.scene)
        gone = delete_range(context.scene, context, range(a, b + 1))
        self.report({'INFO'}, f"Lucent: deleted the cache of {len(gone)} frames")
        return {'FINISHED'}


class LUCENT_OT_cache_check(bpy.types.Operator):
    """Visit every cached frame of the range and find which are stale (their inputs changed since the bake)"""
    bl_idname = "lucent.cache_check"
    bl_label = "Check Cache"
    bl_options = {'REGISTER'}

    poll = LUCENT_OT_cache_delete.poll

    def execute(self, context):
        scene = context.scene
        s = cache_status.summary(scene, context)
        s = cache_status.check_range(context, scene, s['cached'])
        self.report({'WARNING' if s['stale'] else 'INFO'},
                    f"Lucent: {len(s['cached'])} frames cached, {len(s['stale'])} stale")
        return {'FINISHED'}


classes = (LUCENT_OT_bake_frame, LUCENT_OT_preview_enable, LUCENT_OT_preview_disable, LUCENT_OT_cache_delete,
           LUCENT_OT_cache_bake, LUCENT_OT_cache_check)
