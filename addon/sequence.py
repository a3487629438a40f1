"""Bake a frame range into per-frame caches (and optional VDB/EXR exports).

The work lives in SequenceJob, a step function with no UI: prepare() checks everything that can
fail before any frame is baked (objects, lights, settings, writable folders), step() bakes one
frame through the frame pipeline (pipeline.bake_frame: gather -> engine, with the cache files and
exports written as each object's result comes back), cancel() and finish() put the scene back.
LUCENT_OT_bake_sequence is a thin modal shell around it (progress bar, status text, Esc cancels
between frames or inside the engine via its progress callback); execute(), which is what runs in
`blender -b` and from the CLI, drives the same steps synchronously. Tests call the step function
directly.
"""

import contextlib
import os
import time

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty, StringProperty

from . import (bridge, cache, cache_status, contract, export, frames, gather, pipeline, playback, preferences,
               preview_sequence, volume_texture, writeback)


class JobError(Exception):
    """A bake that cannot start or go on. code is the CLI's exit status (docs/cli.md)."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


# Exit codes shared with cli.py (docs/cli.md).
EXIT_USAGE = 2          # bad arguments or settings
EXIT_NO_OBJECTS = 3     # a named object is missing, or no object is enabled
EXIT_NO_LIGHTS = 4      # no light in the scene
EXIT_UNWRITABLE = 5     # output or cache folder cannot be written
EXIT_BAKE = 6           # the engine failed on a frame
EXIT_CANCELLED = 7      # cancelled (Esc, Ctrl-C)
EXIT_INTERNAL = 10      # anything else


def attach_uvs(ob, depsgraph):
    """(uv (T,3,2) float32 per corner of uv_triangles, uv_triangles (T,3) vertex ids into a job's
    points), or (None, None) when the mesh has no UV map: from the evaluated mesh, whose vertices
    are the points."""
    owner = ob.evaluated_get(depsgraph)
    me = owner.to_mesh()
    try:
        me.calc_loop_triangles()
        nt = len(me.loop_triangles)
        layer = me.uv_layers.active
        if layer is None or nt == 0:
            return None, None
        uv = np.empty(len(layer.data) * 2, np.float32)
        layer.data.foreach_get("uv", uv)
        loops = np.empty(nt * 3, np.int32)
        me.loop_triangles.foreach_get("loops", loops)
        verts = np.empty(nt * 3, np.int32)
        me.loop_triangles.foreach_get("vertices", verts)
        return uv.reshape(-1, 2)[loops.reshape(-1, 3)], verts.reshape(-1, 3)
    finally:
        owner.to_mesh_clear()


def bake_settings(context, ob, overrides=None):
    """gather.bake_settings with the add-on preferences, then overrides. Raises JobError(EXIT_USAGE)."""
    try:
        return gather.bake_settings(context.scene, ob, preferences.get(context), overrides)
    except contract.ContractError as e:
        raise JobError(EXIT_USAGE, f"bad settings: {e}") from None


@contextlib.contextmanager
def _writing(frame, what):
    """A write of the frame's files: a full disk, a file-size limit or a read-only folder is
    JobError(EXIT_UNWRITABLE) naming the file, not an internal error."""
    try:
        yield
    except OSError as e:
        raise JobError(EXIT_UNWRITABLE, f"frame {frame}: cannot write {what}: {e.strerror or e}"
                                        f"{f' ({e.filename})' if e.filename else ''}") from None


class _LivePreviewOff:
    """Turns the live preview off while the job moves the frame (it would rebake each frame)."""

    def __init__(self, scene):
        self.settings = scene.lucent
        self.saved = None

    def __enter__(self):
        # A raw ID-property write: the property's update callback (which switches the preview
        # shader) must not run for a change that is undone when the job ends.
        self.saved = self.settings.live_preview
        self.settings["live_preview"] = False
        playback._state["busy"] = True
        return self

    def __exit__(self, *exc):
        self.settings["live_preview"] = self.saved
        playback._state["busy"] = False
        return False


# ---------------------------------------------------------------------------------------------
# The job.

def parse_frames(text):
    """frames.parse_frames; raises JobError(EXIT_USAGE)."""
    try:
        return frames.parse_frames(text)
    except frames.FrameRangeError as e:
        raise JobError(EXIT_USAGE, str(e)) from None


def chunk_frames(frame_list, chunk):
    """The k-th of n contiguous, near-equal parts of frame_list ('2/4': the second quarter)."""
    try:
        k, n = frames.parse_chunk(chunk)
    except frames.FrameRangeError as e:
        raise JobError(EXIT_USAGE, str(e)) from None
    return frames.part(frame_list, k, n)


def grid_file(root, frame):
    """The frame's radiance atlas (surface per pixel): an OpenEXR image sequence in the cache."""
    return os.path.join(root, "grid", f"radiance_{frame:04d}.exr")


class SequenceJob:
    """Bakes frames into the cache folder, one frame per step().

    frames: list of frame numbers. objects: names (None: every enabled mesh). cache_root: the
    cache folder (None: playback.cache_dir). export_dir: where VDB/EXR sequences go (None: cache_root).
    overrides: bake settings that win over the objects' (e.g. resolution, backend).
    reuse: skip objects whose cache entry already holds the same input hash.
    baker: callable(job, settings, progress) -> bake dict (default: bridge.bake).
    """

    def __init__(self, context, frames, objects=None, cache_root=None, export_dir=None, vdb=False, exr=False,
                 exr_size=256, overrides=None, reuse=True, baker=None, write_current=True):
        self.context = context
        self.scene = context.scene
        self.frames = list(frames)
        self.object_names = list(objects) if objects else None
        self.cache_root = cache_root
        self.export_dir = export_dir
        self.vdb, self.exr, self.exr_size = vdb, exr, int(exr_size)
        self.overrides = dict(overrides or {})
        self.reuse = reuse
        self.baker = baker
        self.write_current = write_current
        self.pixel = pipeline.per_pixel(self.scene)  # the surface per pixel: an atlas per frame
        self.index = 0
        self.cancel_requested = False
        self.frame_fraction = 0.0  # progress inside the current frame, from the engine's callback
        self.records = []        # one dict per baked frame: timings and statuses
        self.warnings = []
        self.objects = []
        self.settings = {}
        self._frame_saved = None
        self._live = None
        self.temporaries_removed = 0  # files that killed jobs left (cache.clean_temporaries)

    # -- before anything is baked: every check that can fail ----------------------------------
    def prepare(self):
        scene = self.scene
        if not self.frames:
            raise JobError(EXIT_USAGE, "no frames to bake")
        if self.object_names:
            missing = [n for n in self.object_names if n not in scene.objects]
            if missing:
                raise JobError(EXIT_NO_OBJECTS, f"object(s) not in scene '{scene.name}': {', '.join(missing)}")
            obs = [scene.objects[n] for n in self.object_names]
            not_mesh = [o.name for o in obs if o.type != "MESH"]
            if not_mesh:
                raise JobError(EXIT_NO_OBJECTS, f"not mesh objects: {', '.join(not_mesh)}")
        else:
            obs = gather.enabled_objects(scene)
            if not obs:
                raise JobError(EXIT_NO_OBJECTS, "no object has Lucent enabled (Object > Lucent > Enabled)")
        self.objects = obs
        lights, notes = gather.scene_lights(scene, self.context.evaluated_depsgraph_get(), for_render=True)
        if not lights:
            raise JobError(EXIT_NO_LIGHTS, f"scene '{scene.name}' has no usable light for the render"
                                           f"{': ' + '; '.join(notes) if notes else ''}")
        # return_volume: the VDB and UV-space exports need the radiance volume (it does not change
        # the cache key).
        self.settings = {o.name: bake_settings(self.context, o, dict(self.overrides,
                                                                     return_volume=self.vdb or self.exr))
                         for o in obs}
        if self.cache_root is None:
            self.cache_root = playback.cache_dir(self.context)
        if self.export_dir is None:
            self.export_dir = self.cache_root
        # The folders the frames go to, too: a read-only frames/ would fail only at the first manifest.
        for folder in {self.cache_root, self.export_dir, os.path.join(self.cache_root, cache.MANIFEST_DIR),
                       os.path.join(self.cache_root, cache.OBJECTS_DIR)}:
            try:
                cache.check_writable(folder)
            except cache.CacheError as e:
                raise JobError(EXIT_UNWRITABLE, str(e)) from None
        self.temporaries_removed = len(cache.clean_temporaries(self.cache_root))
        if self.vdb:
            try:
                export.check_vdb_writer()
            except Exception as e:  # noqa: BLE001 - whatever the writer raises, the job cannot start
                raise JobError(EXIT_USAGE, f"OpenVDB export is not available: {type(e).__name__}: {e}") from None
        if any(s.backend == "GPU" for s in self.settings.values()):
            try:
                bridge.native().gpu_info()
            except Exception as e:  # RuntimeError from the engine: no GL 4.3 compute here
                raise JobError(EXIT_USAGE, f"the GPU backend is not available here: {e}") from None
        self._frame_saved = (scene.frame_current, scene.frame_subframe)
        self._live = _LivePreviewOff(scene).__enter__()
        return self

    @property
    def done(self):
        return self.index >= len(self.frames)

    @property
    def fraction(self):
        return self.index / max(len(self.frames), 1)

    def _progress(self, f):
        """The engine's progress callback (fraction of the frame): True cancels inside the engine."""
        self.frame_fraction = f
        return self.cancel_requested

    def _bake(self, frame):
        """The engine call for one job: the baker, its failures as JobError (which stops the frame)."""
        def bake(job, settings, progress=None):
            try:
                return (self.baker or bridge.bake)(job, settings, progress=progress)
            except JobError:
                raise
            except Exception as e:  # noqa: BLE001 - any failure of the engine call fails the frame
                if self.cancel_requested or isinstance(e, bridge.Cancelled):
                    raise JobError(EXIT_CANCELLED, f"cancelled at frame {frame}") from None
                raise JobError(EXIT_BAKE, f"frame {frame}, object '{job.object}': {e}") from None
        return bake

    # -- one frame ----------------------------------------------------------------------------
    def step(self):
        """Bakes the next frame for every object, writes its files and then its manifest.

        Returns the frame's record. Raises JobError(EXIT_CANCELLED) when cancelled inside the
        engine and JobError(EXIT_BAKE) when the engine fails; the frame is then not cached.
        """
        if self.done:
            return None
        frame = self.frames[self.index]
        t0 = time.perf_counter()
        self.scene.frame_set(frame)
        depsgraph = self.context.evaluated_depsgraph_get()
        rec = {"frame": frame, "objects": {}, "stages_ms": {}}
        stages = rec["stages_ms"]

        def add(name, ms):
            stages[name] = stages.get(name, 0.0) + ms

        add("frame_set_ms", (time.perf_counter() - t0) * 1e3)
        entries = {}
        written = []

        def reuse(job):
            _, status = cache.lookup(self.cache_root, job.object, frame, key=playback.cache_key(job),
                                     num_points=job.num_points)
            if status == "corrupt":
                self.warnings.append(f"frame {frame}: the cache of '{job.object}' was damaged; rebaked")
            # Per pixel every frame's atlas is baked whole; exports need the engine's volume.
            if status != "hit" or not self.reuse or self.vdb or self.exr or self.pixel:
                return False
            entries[job.object] = cache.read_manifest(self.cache_root, frame)["objects"][job.object]
            rec["objects"][job.object] = {"status": "reused", "points": job.num_points}
            return True

        def on_result(job, res):
            for k, v in res.get("times", {}).items():
                add(k, float(v))
            rad = np.asarray(res["radiance"], np.float32)
            with _writing(frame, f"the cache of '{job.object}'"):
                t = time.perf_counter()
                entry = cache.write_object(self.cache_root, job.object, frame, rad, playback.cache_key(job))
                written.append(entry["file"])
                add("cache_write_ms", (time.perf_counter() - t) * 1e3)
                export_files(job, res, rad, entry)
            entries[job.object] = entry
            rec["objects"][job.object] = {"status": "baked", "points": job.num_points,
                                          "max": float(rad.max()) if rad.size else 0.0}

        def export_files(job, res, rad, entry):
            t = time.perf_counter()
            ob = self.scene.objects[job.object]
            if self.vdb:
                g = res["grid"]
                entry["grid"] = {"origin": [float(x) for x in g.origin], "voxel_size": float(g.voxel_size),
                                 "shape": list(g.shape)}
                entry["vdb"] = os.path.relpath(
                    export.write_vdb_frame(self.export_dir, job.object, frame, res["volume"], g.origin, g.voxel_size,
                                           solid=g.solid), self.cache_root)
            if self.exr:
                uv, uv_triangles = attach_uvs(ob, depsgraph)
                if uv is None:
                    self.warnings.append(f"'{job.object}' has no UV map; no EXR written")
                else:
                    e = volume_texture.grid_entry(ob, res)
                    sample = export.grid_sampler(e["volume"], e["mask"], e["origin"], e["voxel_size"])
                    rgba = export.grid_texture(uv, job.vertices[uv_triangles], sample, self.exr_size)
                    entry["exr"] = os.path.relpath(export.write_exr_frame(self.export_dir, job.object, frame, rgba),
                                                   self.cache_root)
            if self.vdb or self.exr:
                add("export_ms", (time.perf_counter() - t) * 1e3)

        try:
            try:
                fr = pipeline.bake_frame(self.scene, depsgraph, self.objects, progress=self._progress, for_render=True,
                                         settings=self.settings, reuse=reuse, on_result=on_result,
                                         baker=self._bake(frame), write=False)
            except gather.NoLightsError as e:
                raise JobError(EXIT_NO_LIGHTS, f"frame {frame}: {e}") from None
            except bridge.Cancelled:
                raise JobError(EXIT_CANCELLED, f"cancelled at frame {frame}") from None
            if fr.errors:  # every object's own message, not only the first
                raise JobError(EXIT_BAKE, f"frame {frame}: " + "; ".join(fr.errors.values()))
            if self.pixel:
                t = time.perf_counter()
                try:
                    os.makedirs(os.path.dirname(self.grid_file(frame)), exist_ok=True)
                    pipeline.write_grid_frame(self.scene, fr, frame, self.grid_file(frame))
                except (OSError, bridge.BridgeError) as e:
                    raise JobError(EXIT_UNWRITABLE, f"frame {frame}: the grid texture: {e}") from None
                add("grid_texture_ms", (time.perf_counter() - t) * 1e3)
            with _writing(frame, "its manifest"):
                # The frame's other objects (a rebake of some of them) keep their entries.
                kept = {k: v for k, v in cache.valid_entries(self.cache_root, frame).items()
                        if k not in {o.name for o in self.objects}}
                t = time.perf_counter()
                cache.write_manifest(self.cache_root, frame, dict(kept, **entries),
                                     info={"scene": self.scene.name, "stages_ms": stages})
                add("manifest_ms", (time.perf_counter() - t) * 1e3)
        except BaseException:
            # The frame's manifest is unchanged, so what this step wrote is not a cache: remove it,
            # but never a file the manifest names (the same key baked again): that one stays a hit.
            cache.discard(self.cache_root, frame, written)
            raise
        cache.prune(self.cache_root, frame, objects=list(entries))  # the files of earlier keys
        add("gather_ms", fr.gather_ms)
        add("medium_source_ms", fr.medium_source_ms)
        for note in fr.messages:
            if note not in self.warnings:
                self.warnings.append(note)
        rec["total_ms"] = (time.perf_counter() - t0) * 1e3
        self.records.append(rec)
        self.index += 1
        return rec

    def run(self):
        """Every remaining step, synchronously (execute(), the CLI)."""
        try:
            while not self.done:
                if self.cancel_requested:
                    raise JobError(EXIT_CANCELLED, "cancelled")
                self.step()
        except KeyboardInterrupt:
            self.cancel()
            raise JobError(EXIT_CANCELLED, "cancelled (interrupt)") from None
        except BaseException:
            self.cancel()
            raise
        self.finish()
        return self.records

    # -- leaving ------------------------------------------------------------------------------
    def _restore(self):
        if self.records and self.cache_root:
            playback.remember(self.scene, self.cache_root, self.overrides)
        if self._live is not None:
            self._live.__exit__(None, None, None)
            self._live = None
        if self._frame_saved is not None:
            f, sub = self._frame_saved
            self._frame_saved = None
            self.scene.frame_set(f, subframe=sub)

    def cancel(self):
        """Stops after the frames done so far; they stay cached, the frame in progress does not."""
        self.cancel_requested = True
        self._restore()

    def grid_file(self, frame):
        return grid_file(self.cache_root, frame)

    def _show_grid_sequence(self):
        """The preview reads the baked atlas as an image sequence, so any Blender (with the add-on
        or without it) plays and renders every frame; the placement is keyed on the objects."""
        done = sorted(r["frame"] for r in self.records)
        first = done[0]
        if done != list(range(first, first + len(done))):
            self.warnings.append("the baked frames are not contiguous: the grid sequence plays from "
                                 f"{first} and frames without a file show nothing")
        path = self.grid_file(first)
        if bpy.data.filepath:
            try:
                path = bpy.path.relpath(path)
            except ValueError:  # another drive
                pass
        volume_texture.use_sequence(path, first, done[-1] - first + 1)
        preview_sequence.show_sequence(self.scene)  # a live view of an earlier edit gives way to the bake
        for ob in self.objects:
            writeback.preview_enable(ob, self.scene.lucent.intensity, "PIXEL")

    def finish(self):
        """Restores the frame and shows the cached result of the current frame."""
        self._restore()
        if self.pixel and self.records:
            self._show_grid_sequence()
            return
        if self.write_current:
            try:
                dg = self.context.evaluated_depsgraph_get()
                self.playback = playback.apply_cache(self.context, self.scene, dg, self.cache_root,
                                                     self.scene.frame_current, objects=self.objects)
                bad = {k: v for k, v in self.playback.items() if v not in ("hit", "missing")}
                for k, v in bad.items():
                    self.warnings.append(f"'{k}' at frame {self.scene.frame_current}: cache {v}")
            except Exception as e:
                self.warnings.append(f"could not show the cached frame: {e}")

    def summary(self):
        totals = {}
        for r in self.records:
            for k, v in r["stages_ms"].items():
                totals[k] = totals.get(k, 0.0) + v
        return {"frames": [r["frame"] for r in self.records], "objects": [o.name for o in self.objects],
                "cache": self.cache_root, "per_frame": self.records,
                "stage_totals_ms": {k: round(v, 3) for k, v in totals.items()}, "warnings": self.warnings,
                "temporaries_removed": self.temporaries_removed}


# ---------------------------------------------------------------------------------------------
# The operator.

class LUCENT_OT_bake_sequence(bpy.types.Operator):
    """Bake Lucent radiance for a frame range into the cache folder (Esc cancels)"""

    bl_idname = "lucent.bake_sequence"
    bl_label = "Bake Lucent Sequence"
    # UNDO: the bake writes the current frame's result onto the objects.
    bl_options = {"REGISTER", "UNDO"}

    # Start and End not given: the scene's frame range (_range).
    frame_start: IntProperty(name="Start", description="First frame to bake (default: the scene's start)",
                             default=1)
    frame_end: IntProperty(name="End", description="Last frame to bake, inclusive (default: the scene's end)",
                           default=250)
    use_scene_range: BoolProperty(name="Scene Range", description="Bake the scene's frame range instead of Start/End",
                                  default=False)
    export_vdb: BoolProperty(name="Export OpenVDB", description="Also write the radiance volume per frame as .vdb",
                             default=False)
    export_exr: BoolProperty(name="Export OpenEXR", description="Also write a UV-space radiance texture per frame",
                             default=False)
    cache_folder: StringProperty(name="Cache Folder", subtype="DIR_PATH", default="",
                                 description="Folder for the caches (empty: the add-on preference or //lucent_cache/)")

    _job = None
    _timer = None
    _dialog = False  # invoke showed the dialog: its OK runs execute(), which goes modal

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.mode == "OBJECT"

    def _range(self, context):
        scene, props = context.scene, self.properties
        if self.use_scene_range:
            return scene.frame_start, scene.frame_end
        return (self.frame_start if props.is_property_set("frame_start") else scene.frame_start,
                self.frame_end if props.is_property_set("frame_end") else scene.frame_end)

    def _make_job(self, context):
        a, b = self._range(context)
        reason = cache_status.refusal(context, self.cache_folder)
        if reason:
            raise JobError(EXIT_USAGE, f"Lucent: {reason}")
        if b < a:
            raise JobError(EXIT_USAGE, f"frame_end ({b}) is before frame_start ({a})")
        root = bpy.path.abspath(self.cache_folder) if self.cache_folder else None
        return SequenceJob(context, range(a, b + 1), cache_root=root and playback.cache_dir(context, root),
                           vdb=self.export_vdb, exr=self.export_exr).prepare()

    def execute(self, context):
        if self._dialog:
            return self._start_modal(context)  # OK in the dialog: bake in steps, Esc cancels
        try:
            job = self._make_job(context)
            wm = context.window_manager
            wm.progress_begin(0, len(job.frames))
            try:
                while not job.done:
                    job.step()
                    wm.progress_update(job.index)
                job.finish()
            except BaseException:
                job.cancel()
                raise
            finally:
                wm.progress_end()
        except JobError as e:
            self.report({"WARNING" if e.code == EXIT_CANCELLED else "ERROR"}, str(e))
            return {"CANCELLED"}
        for w in job.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"Lucent: baked {len(job.records)} frames into {job.cache_root}")
        return {"FINISHED"}

    def invoke(self, context, event):
        # Start and End from the scene's range; a caller that set them (the Cache panel) starts at once.
        if not self.properties.is_property_set("frame_start"):
            self.frame_start, self.frame_end = self._range(context)
            self._dialog = True
            return context.window_manager.invoke_props_dialog(self)
        return self._start_modal(context)

    def _start_modal(self, context):
        try:
            self._job = self._make_job(context)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, len(self._job.frames))
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        self._status(context)
        return {"RUNNING_MODAL"}

    def _status(self, context, text=None):
        job = self._job
        if text is None and job is not None and not job.done:
            text = f"Lucent: baking frame {job.frames[job.index]} ({job.index + 1}/{len(job.frames)}), Esc to cancel"
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _end(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._status(context, None)
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()
            self._end(context)
            self.report({"WARNING"}, f"Lucent: cancelled; {len(job.records)} frames cached")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            job.step()
        except JobError as e:
            job.cancel()
            self._end(context)
            self.report({"WARNING" if e.code == EXIT_CANCELLED else "ERROR"}, str(e))
            return {"CANCELLED"}
        except Exception as e:
            job.cancel()
            self._end(context)
            self.report({"ERROR"}, f"Lucent: {type(e).__name__}: {e}")
            return {"CANCELLED"}
        context.window_manager.progress_update(job.index)
        if job.done:
            job.finish()
            self._end(context)
            for w in job.warnings:
                self.report({"WARNING"}, w)
            self.report({"INFO"}, f"Lucent: baked {len(job.records)} frames into {job.cache_root}")
            return {"FINISHED"}
        self._status(context)
        return {"RUNNING_MODAL"}


classes = (LUCENT_OT_bake_sequence,)
