"""Operators: bake the current frame, switch the preview shader on and off.

The work is in plain functions (bake_frame, bake_jobs, write_results) that the live preview
(handlers.py), the sequence bake (sequence.py) and tests call directly; the operator classes only
check the context, report and handle Esc."""

import threading
import time

import bpy
from bpy.props import BoolProperty

from . import bridge, gather, preferences, properties, writeback


class FrameResult:
    """What one bake_frame call did: per object 'baked' / 'skipped' / 'failed' (+ message)."""

    def __init__(self):
        self.status = {}      # object name -> 'baked' | 'skipped' | 'failed' | 'shared'
        self.messages = []    # user-facing notes and warnings
        self.times = {k: 0.0 for k in properties.STAGES}
        self.addon_ms = 0.0
        self.medium_source_ms = 0.0  # add-on side medium source evaluation (media.apply), included in addon_ms
        self.results = {}     # object name -> engine result dict (not kept by the operator)
        self.jobs = {}
        self.errors = {}      # object name -> why it failed

    @property
    def baked(self):
        return [k for k, v in self.status.items() if v == 'baked']


def shared_mesh_owners(objects):
    """{object name: name of the object whose result the shared mesh holds} for linked duplicates:
    the attribute lives on the mesh, so only one user per mesh (the first by name) is baked."""
    first, shared = {}, {}
    for ob in objects:
        owner = first.setdefault(ob.data.name, ob.name)
        if owner != ob.name:
            shared[ob.name] = owner
    return shared


def make_single_user(objects):
    """Gives every enabled object but the first user of a shared mesh its own copy of the mesh
    (what Object > Relation > Make Single User > Object Data does). Returns the names of the
    objects that got a copy."""
    changed = []
    for name in shared_mesh_owners(objects):
        ob = bpy.data.objects[name]
        ob.data = ob.data.copy()
        changed.append(name)
    return changed


def gather_jobs(scene, depsgraph, objects=None, for_render=False, prefs=None, overrides=None, known_hashes=None):
    """(jobs list, FrameResult with notes and failures). Gathering reads Blender data only.
    overrides: settings that replace the scene's (e.g. the Draft preset during playback).
    known_hashes: {object name: input hash of its current result}; such jobs come back
    'unchanged' (see gather.gather_object)."""
    fr = FrameResult()
    objects = gather.enabled_objects(scene) if objects is None else list(objects)
    shared = shared_mesh_owners(objects)
    lights, notes = gather.scene_lights(scene, depsgraph, for_render)
    fr.messages.extend(notes)
    jobs = []
    for ob in objects:
        if ob.name in shared:
            fr.status[ob.name] = 'shared'
            fr.messages.append(f"'{ob.name}' shares its mesh with '{shared[ob.name]}', which holds the result; "
                               f"make it single user (Object > Relation > Make Single User) to bake it apart")
            continue
        if ob.data.library is not None:
            fr.status[ob.name] = 'failed'
            fr.messages.append(f"'{ob.name}': its mesh is linked from a library and cannot hold the result; make it local")
            continue
        if ob.mode == 'EDIT':
            fr.status[ob.name] = 'failed'
            fr.messages.append(f"'{ob.name}' is in Edit Mode: skipped")
            continue
        settings = gather.bake_settings(scene, ob, prefs)
        if overrides:
            settings.update({k: (int(v) if k == 'connectivity' else v) for k, v in overrides.items()})
        try:
            job = gather.gather_object(ob, scene, depsgraph, lights=lights, settings=settings, for_render=for_render,
                                       known_hash=(known_hashes or {}).get(ob.name))
        except gather.GatherError as e:
            fr.status[ob.name] = 'failed'
            fr.messages.append(str(e))
            continue
        job['settings'] = settings
        if not job.get('unchanged'):
            fr.medium_source_ms += job.get('medium_source_ms', 0.0)  # media.apply, run by gather_object
            fr.messages.extend(job['notes'])
        jobs.append(job)
    if jobs and not lights:
        raise gather.GatherError("no visible lights in the scene: nothing lights the enabled objects")
    return jobs, fr


def bake_jobs(jobs, fr, progress=None):
    """Runs the engine on each job (no bpy access: may run on a worker thread). Raises
    bridge.Cancelled; engine errors are recorded per object."""
    n = max(len(jobs), 1)
    for i, job in enumerate(jobs):
        def sub(f, i=i):
            return bool(progress((i + f) / n)) if progress else False
        try:
            res = bridge.bake(job, job['settings'], progress=sub)
        except bridge.BridgeError as e:
            fr.status[job['object']] = 'failed'
            fr.errors[job['object']] = str(e)
            fr.messages.append(f"'{job['object']}': {e}")
            continue
        fr.results[job['object']] = res
        fr.jobs[job['object']] = job
        for k in properties.STAGES:
            fr.times[k] += float(res['times'].get(k + '_ms', 0.0))
    return fr


def write_results(scene, fr):
    """Writes every successful result; an object whose vertex count changed since gathering is
    reported, not written."""
    for name, res in fr.results.items():
        ob = scene.objects.get(name)
        if ob is None:
            continue
        try:
            writeback.write_radiance(ob.data, res['radiance'])
        except writeback.WritebackError as e:
            fr.status[name] = 'failed'
            fr.errors[name] = str(e)
            fr.messages.append(str(e))
            continue
        fr.status[name] = 'baked'
        ob.lucent.last_message = f"baked {res['radiance'].shape[0]} points in {res['times'].get('total_ms', 0):.0f} ms"
    return fr


def record(scene, fr):
    s = scene.lucent
    for k in properties.STAGES:
        setattr(s, 'time_' + k, fr.times[k])
    s.time_addon = fr.addon_ms
    s.time_medium_source = fr.medium_source_ms
    s.last_frame = scene.frame_current
    for name, err in fr.errors.items():
        ob = scene.objects.get(name)
        if ob is not None:
            ob.lucent.last_message = f"failed: {err}"[:1000]
    failed = [k for k, v in fr.status.items() if v == 'failed']
    s.last_message = (f"{len(fr.baked)} baked" + (f", {len(failed)} failed" if failed else "")
                      + (f" in {fr.times['total']:.0f} ms" if fr.baked else ""))


def bake_frame(scene, depsgraph, objects=None, progress=None, for_render=False, context=None):
    """Bakes the current frame of the enabled objects (or `objects`) and writes the results only
    if nothing was cancelled. Raises bridge.Cancelled (nothing written) or gather.GatherError.
    Returns a FrameResult."""
    t0 = time.perf_counter()
    prefs = preferences.get(context)
    jobs, fr = gather_jobs(scene, depsgraph, objects, for_render, prefs)
    t1 = time.perf_counter()
    bake_jobs(jobs, fr, progress)
    t2 = time.perf_counter()
    write_results(scene, fr)
    fr.addon_ms = 1000.0 * ((t1 - t0) + (time.perf_counter() - t2))
    record(scene, fr)
    return fr


def _report_frame(op, fr):
    for m in fr.messages:
        op.report({'WARNING'}, m)
    failed = [k for k, v in fr.status.items() if v == 'failed']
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
            fr = bake_frame(scene, context.evaluated_depsgraph_get(), context=context)
        except bridge.Cancelled:
            self.report({'WARNING'}, "Lucent: bake cancelled; nothing was changed")
            return {'CANCELLED'}
        except (gather.GatherError, bridge.BridgeError) as e:
            scene.lucent.last_message = str(e)
            self.report({'ERROR'}, f"Lucent: {e}")
            return {'CANCELLED'}
        if not fr.status:
            self.report({'WARNING'}, "Lucent: no mesh has Lucent enabled (Object properties > Lucent)")
            return {'CANCELLED'}
        return _report_frame(self, fr)

    def invoke(self, context, event):
        # Interactive path: gather here, run the engine on a worker thread, poll for Esc in modal().
        scene = context.scene
        if self.make_single_user:
            make_single_user(gather.enabled_objects(scene))
        try:
            self._t0 = time.perf_counter()
            self._jobs, self._fr = gather_jobs(scene, context.evaluated_depsgraph_get(),
                                               prefs=preferences.get(context))
        except gather.GatherError as e:
            self.report({'ERROR'}, f"Lucent: {e}")
            return {'CANCELLED'}
        if not self._jobs:
            return _report_frame(self, self._fr) if self._fr.status else self.execute(context)
        self._cancel = False
        self._progress = 0.0
        self._error = None

        def progress(f):
            self._progress = f
            return self._cancel

        def work():
            try:
                bake_jobs(self._jobs, self._fr, progress)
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
        scene = context.scene
        t2 = time.perf_counter()
        write_results(scene, self._fr)
        self._fr.addon_ms = 1000.0 * (time.perf_counter() - t2)
        record(scene, self._fr)
        return _report_frame(self, self._fr)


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
            writeback.preview_enable(ob, context.scene.lucent.intensity)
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


classes = (LUCENT_OT_bake_frame, LUCENT_OT_preview_enable, LUCENT_OT_preview_disable)
# The sequence bake operator (LUCENT_OT_bake_sequence) lives in sequence.py and registers from
# there: __init__.py adds sequence.classes after these.
