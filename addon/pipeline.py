"""The frame pipeline: gather -> engine -> write-back, once per frame, for every entry point.

frame() is the pipeline: the Bake Frame operator (operators.py) runs it with the engine stage on a
worker thread, and bake_frame() runs it on the calling thread for the operator's synchronous path,
the live preview (handlers.py) and the sequence bake (sequence.py, and through it the command
line, cli.py and batch.py). Cache playback (playback.py) writes cached radiance through the same
write_back() without running the engine.

  gather_frame  bpy: the scene's lights once, then one contract.BakeJob per object (gather.py)
  run_engine    no bpy: one bridge.bake per job (one ln.bake call each; one per colour level for a
                textured colour, bridge._bake_levels), errors kept per object
  write_back    bpy: the radiance into the scene's grid atlas and each object's placement (surface
                'PIXEL', volume_texture.py) or onto each object's evaluated geometry (surface
                'VERTEX', writeback.py and vertex_proxy.py), only once all baked
"""

import time

import numpy as np

from . import bridge, contract, gather, preview_sequence, volume_texture, writeback


class FrameResult:
    """What one frame did: per object 'baked' / 'reused' / 'skipped' (opaque) / 'failed' (+ message)."""

    def __init__(self):
        self.status = {}      # object name -> 'baked' | 'reused' | 'skipped' | 'failed'
        self.messages = []    # user-facing notes and warnings
        self.times = {k: 0.0 for k in contract.STAGES}  # engine ms per stage, summed over objects
        self.gather_ms = 0.0          # gather_frame, wall
        self.engine_call_ms = 0.0     # run_engine, wall: the engine's total plus the bridge's conversions
        self.writeback_ms = 0.0       # write_back, wall
        self.addon_ms = 0.0           # gathering and writing back in Blender
        self.medium_source_ms = 0.0   # media.py's share of gathering
        self.results = {}     # object name -> engine result dict
        self.jobs = {}        # object name -> the contract.BakeJob it baked
        self.errors = {}      # object name -> why it failed
        self.changed = 0      # jobs that were not unchanged (sent to the engine or reused)
        self.texture_ms = {}  # per pixel: volume_texture.write_grids' times of the write-back

    @property
    def baked(self):
        return [k for k, v in self.status.items() if v == 'baked']

    def fail(self, name, message):
        self.status[name] = 'failed'
        self.errors[name] = message
        self.messages.append(message)


def shared_mesh_owners(objects):
    """{object name: name of the first object by name that uses the same mesh} for linked
    duplicates (Bake Frame's Make Single User). Each object holds its own result either way."""
    first, shared = {}, {}
    for ob in objects:
        owner = first.setdefault(ob.data.name, ob.name)
        if owner != ob.name:
            shared[ob.name] = owner
    return shared


NO_POINTS = np.empty((0, 3), np.float32)
NO_POINTS.flags.writeable = False


def gather_frame(scene, depsgraph, objects=None, for_render=False, prefs=None, overrides=None, settings=None,
                 known_hashes=None, hash_only=False, writing=True):
    """(jobs, FrameResult): one contract.BakeJob per object that can be baked; the others are in
    the FrameResult as 'failed' with a message. Reads Blender data only.

    objects: default every enabled mesh. prefs: the add-on preferences dict (threads, memory).
    overrides: settings that replace the scene's (e.g. the Draft preset during playback), or
    settings: {object name: BakeSettings} made already (the sequence bake checks them up front).
    known_hashes: {object name: input hash of its current result}; such jobs come back unchanged.
    hash_only: every job comes back unchanged (only the input hash; cache playback).
    writing: the results go onto the objects (a modifier per vertex, placement properties per
    pixel), so library objects and objects in Edit Mode are left out (the sequence bake writes
    caches instead, one per object).
    Raises gather.NoLightsError when there is something to bake and no light."""
    t0 = time.perf_counter()
    fr = FrameResult()
    view_layer = getattr(depsgraph, 'view_layer', None)
    objects = gather.enabled_objects(scene, fr.messages, view_layer) if objects is None else list(objects)
    # Each object's result goes to its own properties (per pixel) or proxy (per vertex): linked
    # duplicates bake apart.
    pixel = per_pixel(scene)
    lights, notes = gather.scene_lights(scene, depsgraph, for_render)
    fr.messages.extend(notes)
    jobs = []
    for ob in objects:
        if writing and ob.library is not None:
            fr.fail(ob.name, f"'{ob.name}' is linked from a library and cannot hold the result; make it local")
            continue
        if writing and ob.mode == 'EDIT':
            fr.fail(ob.name, f"'{ob.name}' is in Edit Mode: skipped")
            continue
        try:
            s = settings[ob.name] if settings is not None else gather.bake_settings(scene, ob, prefs, overrides)
            if pixel and not s.return_volume:
                s = s.replace(return_volume=True)
            # Auto Quality: only on the scene's own quality (not an object's resolution, a playback
            # draft's overrides, or settings made up front by the sequence bake).
            auto = (scene.lucent.auto_quality and settings is None and not overrides
                    and ob.lucent.use_scene_quality)
            job = gather.gather_object(ob, scene, depsgraph, lights=lights, settings=s, for_render=for_render,
                                       known_hash=(known_hashes or {}).get(ob.name), hash_only=hash_only, auto=auto)
        except gather.OpaqueObjectError as e:
            fr.status[ob.name] = 'skipped'  # nothing to bake: a message, not a failure
            fr.messages.append(str(e))
            continue
        except (gather.GatherError, contract.ContractError) as e:
            fr.fail(ob.name, str(e))
            continue
        if not job.unchanged:
            fr.medium_source_ms += job.medium_source_ms
            fr.messages.extend(job.notes)
            if pixel and writing:
                # Per pixel the write-back reads the radiance grid alone (write_back), so the engine
                # samples no points: sampling the dragon's 100k vertices took 5-7 ms of each bake.
                job.points = NO_POINTS
        jobs.append(job)
    if jobs and not lights:
        raise gather.NoLightsError(gather.no_lights_message(notes))
    fr.gather_ms = 1000.0 * (time.perf_counter() - t0)
    return jobs, fr


def run_engine(jobs, fr, progress=None, reuse=None, on_result=None, baker=None):
    """Runs the engine on each job that is not unchanged: one bridge.bake each. No bpy access of
    its own, so the operator runs it on a worker thread.

    progress: callable(fraction of the frame) -> bool, True cancels. reuse: callable(job) -> bool,
    True when the job's result is already kept elsewhere (the sequence bake's cache): it is marked
    'reused' and not baked. on_result: callable(job, result), after each bake (the sequence bake's
    cache files and exports). baker: callable(job, settings, progress) in place of bridge.bake (the
    sequence bake's, which stops the frame at the first failure). Raises bridge.Cancelled; engine
    errors are kept per object."""
    t0 = time.perf_counter()
    todo = [j for j in jobs if not j.unchanged]
    fr.changed = len(todo)
    n = max(len(todo), 1)
    for i, job in enumerate(todo):
        if reuse is not None and reuse(job):
            fr.status[job.object] = 'reused'
            continue

        def sub(f, i=i):
            return bool(progress((i + f) / n)) if progress else False
        try:
            res = (baker or bridge.bake)(job, job.settings, progress=sub)
        except bridge.BridgeError as e:
            fr.fail(job.object, f"'{job.object}': {e}")
            continue
        fr.results[job.object] = res
        fr.jobs[job.object] = job
        for k in contract.STAGES:
            fr.times[k] += float(res['times'].get(k + '_ms', 0.0))
        if on_result is not None:
            on_result(job, res)
    fr.engine_call_ms += 1000.0 * (time.perf_counter() - t0)
    return fr


def per_pixel(scene):
    """The preview samples the radiance grid per pixel (Scene.lucent.surface 'PIXEL') and the
    engine has the functions that make its texture."""
    return scene.lucent.surface == 'PIXEL' and bridge.has_grid_texture()


def _write_grids(scene, fr, grids, frame, exr_path):
    # The live preview next to a baked sequence uploads into an image of its own and shows it,
    # leaving the sequence for playback (preview_sequence.py).
    live = preview_sequence.upload_image() if exr_path is None else None
    fr.texture_ms = volume_texture.write_grids(
        grids, bridge.pad_grid, bridge.pack_slices, unit_scale=gather.unit_scale(scene), frame=frame,
        exr_path=exr_path, write_exr=bridge.write_exr_half, image=live, keep=exr_path is None)
    if live is not None:
        preview_sequence.show_live(scene)


def write_grid_frame(scene, fr, frame, exr_path):
    """A sequence frame per pixel: every result's grid into one OpenEXR atlas (exr_path) and the
    placement keyed at frame; meshes are not touched."""
    grids = [volume_texture.grid_entry(scene.objects[name], res) for name, res in fr.results.items()
             if 'volume' in res and name in scene.objects]
    if grids:
        _write_grids(scene, fr, grids, frame, exr_path)
    return len(grids)


def preview_surface(scene):
    """The surface the preview shows: 'PIXEL' where per_pixel(scene), else 'VERTEX'."""
    return 'PIXEL' if per_pixel(scene) else 'VERTEX'


def write_back(scene, fr):
    """Writes every result: per pixel (results with a 'volume') into the scene's grid atlas and
    the object's placement properties, else the radiance onto the object's evaluated geometry,
    where an object whose evaluated vertex count changed since gathering is reported, not
    written. Engine results also set the object's status line (cache playback passes results
    without 'times' and leaves it)."""
    t0 = time.perf_counter()
    grids = []
    for name, res in fr.results.items():
        ob = scene.objects.get(name)
        if ob is None:
            continue
        if 'volume' in res and per_pixel(scene):
            grids.append(volume_texture.grid_entry(ob, res))
            fr.status[name] = 'baked'
            if 'times' in res:
                ob.lucent.last_message = (f"baked a {'x'.join(str(n) for n in res['volume'].shape[:3])} grid in "
                                          f"{res['times'].get('total_ms', 0):.0f} ms")
            continue
        try:
            writeback.write_radiance(ob, res['radiance'])
        except writeback.WritebackError as e:
            fr.fail(name, str(e))
            continue
        fr.status[name] = 'baked'
        if 'times' in res:
            ob.lucent.last_message = (f"baked {res['radiance'].shape[0]} points in "
                                      f"{res['times'].get('total_ms', 0):.0f} ms")
    if grids:
        _write_grids(scene, fr, grids, None, None)
        # A grid is seen only through the preview group, so the bake installs it (and the AOV
        # 'lucent'): a Bake Frame shows its result. preview_enable leaves a material that has it as is.
        for name, res in fr.results.items():
            if 'volume' in res and name in scene.objects:
                writeback.preview_enable(scene.objects[name], scene.lucent.intensity, 'PIXEL')
    fr.writeback_ms = 1000.0 * (time.perf_counter() - t0)
    fr.addon_ms = fr.gather_ms + fr.writeback_ms
    return fr


def record(scene, fr):
    """The frame's timings and status into Scene.lucent (the Scene panel), failures onto objects."""
    s = scene.lucent
    for k in contract.STAGES:
        setattr(s, 'time_' + k, fr.times[k])
    s.time_addon = fr.addon_ms
    s.time_gather = fr.gather_ms
    s.time_engine_call = fr.engine_call_ms
    s.time_writeback = fr.writeback_ms
    s.time_medium_source = fr.medium_source_ms
    s.last_frame = scene.frame_current
    for name, err in fr.errors.items():
        ob = scene.objects.get(name)
        if ob is not None:
            ob.lucent.last_message = f"failed: {err}"[:1000]
    failed = [k for k, v in fr.status.items() if v == 'failed']
    s.last_message = (f"{len(fr.baked)} baked" + (f", {len(failed)} failed" if failed else "")
                      + (f" in {fr.times['total']:.0f} ms" if fr.baked else ""))


class EngineStage:
    """The engine stage of one frame, as frame() yields it: jobs and fr are the gathered jobs and
    the frame's FrameResult; calling it (progress=None) runs run_engine on them, on any thread."""

    def __init__(self, jobs, fr, reuse=None, on_result=None, baker=None):
        self.jobs, self.fr = jobs, fr
        self._kw = dict(reuse=reuse, on_result=on_result, baker=baker)

    def __call__(self, progress=None):
        return run_engine(self.jobs, self.fr, progress, **self._kw)


def frame(scene, depsgraph, objects=None, for_render=False, prefs=None, overrides=None, settings=None,
          known_hashes=None, reuse=None, on_result=None, baker=None, write=True):
    """The frame pipeline, as a generator: gathers (gather_frame), yields the EngineStage for the
    caller to run where it likes (the interactive operator: on a worker thread), then, with
    write=True, writes back and records (write_back, record) and returns the FrameResult (see
    finish). A caller that drops the generator after the engine was cancelled writes nothing. A
    frame where every job came back unchanged (known_hashes) writes and records nothing:
    fr.changed is 0. The arguments are those of the three stages. Raises gather.NoLightsError."""
    if write and per_pixel(scene) and preview_sequence.sequence_shown():
        # The first live atlas next to a sequence must hold every object: the unchanged ones'
        # blocks are in the sequence's files, not in the live preview's kept blocks.
        known_hashes = None
    jobs, fr = gather_frame(scene, depsgraph, objects, for_render, prefs, overrides, settings, known_hashes,
                            writing=write)
    yield EngineStage(jobs, fr, reuse, on_result, baker)
    if write and (fr.changed or known_hashes is None):
        write_back(scene, fr)
        record(scene, fr)
    return fr


def finish(steps):
    """Runs a frame() generator past its engine stage: the write-back. Returns the FrameResult."""
    try:
        next(steps)
    except StopIteration as done:
        return done.value
    raise RuntimeError("the frame pipeline yields once")


def bake_frame(scene, depsgraph, objects=None, progress=None, for_render=False, prefs=None, overrides=None,
               settings=None, known_hashes=None, reuse=None, on_result=None, baker=None, write=True):
    """frame() run through on the calling thread: gather, engine (progress: callable(fraction) ->
    bool, True cancels), write-back. Returns the FrameResult; raises bridge.Cancelled (nothing
    written) or gather.NoLightsError."""
    steps = frame(scene, depsgraph, objects, for_render, prefs, overrides, settings, known_hashes, reuse, on_result,
                  baker, write)
    next(steps)(progress)
    return finish(steps)
