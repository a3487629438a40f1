"""The command line's work (docs/cli.md), run by cli.py once it has enabled the add-on: parse the
options (their ranges and choices are contract.py's), bake the frames through the sequence bake
(sequence.SequenceJob, which bakes each frame through pipeline.bake_frame), optionally render them
with EEVEE and tile a contact sheet, and print the JSON summary."""

import argparse
import json
import math
import os
import signal
import sys
import time
import traceback

import bpy
import numpy as np

from . import cache, contract, demo, files, playback, sequence


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def make_parser():
    p = _Parser(prog="blender -b [scene.blend] -P cli.py --", description="Bake Lucent radiance for a frame range.")
    p.add_argument("--frames", help="frame range: A-B, A, or A-B,C-D (default: the scene's range)")
    p.add_argument("--out", required=True, help="output folder for caches, exports, renders and the summary")
    p.add_argument("--objects", help="comma-separated object names (default: every object with Lucent enabled)")
    p.add_argument("--chunk", help="K/N: bake only the K-th of N contiguous parts of the range (render farms)")
    lo, hi = contract.LIMITS["resolution"]
    p.add_argument("--resolution", type=int, help=f"voxels along the longest axis ({lo}-{hi}; default: the scene's)")
    p.add_argument("--backend", choices=tuple(b.lower() for b in contract.BACKENDS),
                   help="engine backend (default: the scene's)")
    p.add_argument("--vdb", action="store_true", help="also write the radiance volume per frame as OpenVDB")
    p.add_argument("--exr", action="store_true", help="also write a UV-space radiance texture per frame as OpenEXR")
    p.add_argument("--exr-size", type=int, default=256, help="EXR width and height in pixels (default 256)")
    p.add_argument("--demo", action="store_true", help="build the demo scene (Suzanne, back-lit, deforming)")
    p.add_argument("--render", action="store_true", help="render the baked frames with EEVEE to DIR/render/*.png")
    p.add_argument("--render-size", type=int, default=256, help="render width and height (default 256)")
    p.add_argument("--sheet", help="also copy the contact sheet to this PNG path")
    p.add_argument("--no-reuse", action="store_true", help="rebake frames whose cache is already up to date")
    return p


def _argv():
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


def fail(code, message, summary):
    summary.update({"ok": False, "code": code, "error": message})
    print(f"lucent: error: {message}", file=sys.stderr)
    print(json.dumps(summary, separators=(",", ":")))
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(code)


class _Interrupts:
    """SIGINT (Ctrl-C) and SIGTERM (a farm's kill) cancel the bake: the job stops at the next
    progress callback or frame boundary, the frames already written stay cached, and the exit
    status is EXIT_CANCELLED. Blender's own SIGINT handler only flags a break that a bake never
    reads, so these replace it while the command runs. SIGXFSZ is ignored so that a file-size
    limit makes the write fail with EFBIG (exit 5) instead of killing Blender."""

    def __init__(self):
        self.job = None
        self.signal = None

    def __enter__(self):
        self.saved = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        self.saved[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        return self

    def __exit__(self, *exc):
        for s, h in self.saved.items():
            if h is not None:  # None: a handler installed from C (Blender's), which Python cannot put back
                signal.signal(s, h)
        return False

    def _handle(self, signum, frame):
        self.signal = signal.Signals(signum).name
        if self.job is None:  # nothing baked yet: stop where it is
            raise KeyboardInterrupt
        self.job.cancel_requested = True


def main(argv=None):
    t_start = time.perf_counter()
    summary = {"ok": False, "tool": "lucent-cli"}
    try:
        args = make_parser().parse_args(_argv() if argv is None else argv)
    except UsageError as e:
        fail(sequence.EXIT_USAGE, f"bad arguments: {e}", summary)
    with _Interrupts() as interrupts:
        try:
            return _run(args, summary, t_start, interrupts)
        except SystemExit:
            raise
        except (sequence.JobError, KeyboardInterrupt, OSError) as e:
            if interrupts.job is not None:  # what was done before the failure: those frames are cached
                summary.update(interrupts.job.summary())
            code, message = _failure(e, interrupts)
            fail(code, message, summary)
        except BaseException as e:  # noqa: BLE001 - anything left is a bug; say so and exit non-zero
            traceback.print_exc()
            fail(sequence.EXIT_INTERNAL, f"{type(e).__name__}: {e}", summary)


def _failure(e, interrupts):
    """(exit code, message) of an expected failure: the job's, an interrupt's or a write's."""
    if interrupts.signal is not None or isinstance(e, KeyboardInterrupt):
        done = len(interrupts.job.records) if interrupts.job is not None else 0
        return sequence.EXIT_CANCELLED, f"cancelled by {interrupts.signal or 'an interrupt'}; {done} frames are cached"
    if isinstance(e, OSError):  # a write outside the frames (the summary, the renders)
        return sequence.EXIT_UNWRITABLE, f"cannot write: {e.strerror or e}{f' ({e.filename})' if e.filename else ''}"
    return e.code, str(e)


def _settings_json(settings):
    """{object: BakeSettings} as JSON values (an infinite cutoff as the string 'inf')."""
    return {name: {k: (v if not isinstance(v, float) or math.isfinite(v) else str(v)) for k, v in s.as_dict().items()}
            for name, s in settings.items()}


def _run(args, summary, t_start, interrupts):
    scene = bpy.context.scene
    if args.demo:
        scene = demo.build_scene(bpy.context)
    elif not bpy.data.filepath:
        raise sequence.JobError(sequence.EXIT_USAGE, "no .blend file given (pass scene.blend before -P, or --demo)")
    frames = sequence.parse_frames(args.frames) if args.frames else list(range(scene.frame_start, scene.frame_end + 1))
    if args.chunk:
        frames = sequence.chunk_frames(frames, args.chunk)
        if not frames:
            raise sequence.JobError(sequence.EXIT_USAGE, f"chunk {args.chunk} of {len(frames)} frames is empty")
    if args.exr_size < 4 or args.exr_size > 8192:
        raise sequence.JobError(sequence.EXIT_USAGE, "--exr-size must be in [4, 8192]")
    objects = [n.strip() for n in args.objects.split(",") if n.strip()] if args.objects else None
    out = os.path.abspath(args.out)
    overrides = {"resolution": args.resolution, "backend": args.backend}
    summary.update({"blend": bpy.data.filepath or None, "scene": scene.name, "out": out,
                    "chunk": args.chunk, "frames_requested": [frames[0], frames[-1]], "count": len(frames)})

    if objects and args.render:
        # Playback writes enabled objects only; this session's scene is never saved.
        for name in objects:
            ob = scene.objects.get(name)
            if ob is not None and ob.type == "MESH":
                ob.lucent.enabled = True
    job = sequence.SequenceJob(bpy.context, frames, objects=objects, cache_root=out, export_dir=out, vdb=args.vdb,
                               exr=args.exr, exr_size=args.exr_size, overrides=overrides, reuse=not args.no_reuse,
                               write_current=False)
    job.prepare()
    interrupts.job = job
    if args.render:
        _check_render_out(out)
    t = time.perf_counter()
    job.run()
    bake_s = time.perf_counter() - t
    if interrupts.signal is not None:  # between the last frame and here: the job is done, the command is not
        raise sequence.JobError(sequence.EXIT_CANCELLED, "cancelled")
    summary.update(job.summary())
    summary["bake_s"] = round(bake_s, 3)
    summary["settings"] = _settings_json(job.settings)
    if args.render:
        if args.demo:  # Lucent in EEVEE beside EEVEE's own translucency and a Cycles still (demo.py)
            summary["render"] = demo.render_sheet(bpy.context, scene, job.frames, out, size=args.render_size,
                                                  sheet=args.sheet, records=job.records, tile=contact_sheet)
        else:
            summary["render"] = render_frames(bpy.context, scene, job.frames, out, size=args.render_size,
                                              sheet=args.sheet)
    summary["ok"] = True
    summary["code"] = 0
    summary["wall_s"] = round(time.perf_counter() - t_start, 3)
    # Per-job summary file named by its frames, so chunks of one range never overwrite each other.
    name = f"summary_{frames[0]:04d}-{frames[-1]:04d}.json"
    text = json.dumps(summary, indent=1)
    files.atomic_write(os.path.join(out, name), lambda f: f.write(text.encode()))
    print(_human(summary), file=sys.stderr)
    print(json.dumps(summary, separators=(",", ":")))
    sys.stdout.flush()
    return 0


def _human(s):
    """One readable line of timings (stderr; stdout's last line stays the JSON)."""
    n = max(len(s.get("frames", [])), 1)
    t = s.get("stage_totals_ms", {})
    stages = ", ".join(f"{k[:-3]} {t[k] / n:.1f}" for k in ("gather_ms", "voxelize_ms", "rsm_ms", "solve_ms",
                                                           "sample_ms", "cache_write_ms", "export_ms") if k in t)
    line = (f"lucent: baked {len(s.get('frames', []))} frames of {', '.join(s.get('objects', []))} in "
            f"{s.get('bake_s', 0):.2f} s; mean ms per frame: {stages}")
    if "render" in s:
        fr = s["render"]["frames_ms"]
        line += (f"; EEVEE {sum(fr) / 1e3:.1f} s ({sum(fr) / max(len(fr), 1):.0f} ms per frame), "
                 f"sheet {s['render']['sheet']}")
    return line


def _check_render_out(out):
    try:
        cache.check_writable(os.path.join(out, "render"))
    except cache.CacheError as e:
        raise sequence.JobError(sequence.EXIT_UNWRITABLE, str(e)) from None


def render_frames(context, scene, frames, out, size=256, sheet=None):
    """Renders each baked frame with EEVEE (playback writes the cached radiance in
    frame_change_post), then tiles the PNGs into DIR/contact_sheet.png. Returns timings."""
    folder = os.path.join(out, "render")
    os.makedirs(folder, exist_ok=True)
    r = scene.render
    r.engine = "BLENDER_EEVEE"
    r.resolution_x = r.resolution_y = size
    r.resolution_percentage = 100
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    r.use_lock_interface = True  # handlers write mesh data while rendering (bpy.app.handlers docs)
    times, paths = [], []
    for f in frames:
        t = time.perf_counter()
        scene.frame_set(f)
        r.filepath = os.path.join(folder, f"frame_{f:04d}.png")
        bpy.ops.render.render(write_still=True)
        times.append(round((time.perf_counter() - t) * 1e3, 1))
        paths.append(r.filepath)
    t = time.perf_counter()
    sheet_path = os.path.join(out, "contact_sheet.png")
    contact_sheet(paths, sheet_path, columns=6)
    if sheet:
        os.makedirs(os.path.dirname(os.path.abspath(sheet)), exist_ok=True)
        contact_sheet(paths, sheet, columns=6, scale=2)
    return {"frames_ms": times, "sheet": sheet_path, "sheet_ms": round((time.perf_counter() - t) * 1e3, 1),
            "playback": dict(playback._state["last_report"])}


def contact_sheet(paths, dest, columns=6, scale=1, gap=2):
    """Tiles PNGs (all one size) into a grid, row-major from the top left, each shrunk by the
    integer factor scale (box filter). Writes dest as PNG with Blender's image API."""
    tiles = []
    for p in paths:
        img = bpy.data.images.load(p, check_existing=False)
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        t = px.reshape(h, w, 4)
        if scale > 1:  # box filter: the mean of each scale x scale block
            h2, w2 = h // scale, w // scale
            t = t[:h2 * scale, :w2 * scale].reshape(h2, scale, w2, scale, 4).mean(axis=(1, 3))
        tiles.append(t)
    th, tw = tiles[0].shape[:2]
    rows = (len(tiles) + columns - 1) // columns
    H, W = rows * th + (rows + 1) * gap, columns * tw + (columns + 1) * gap
    sheet = np.zeros((H, W, 4), np.float32)
    sheet[..., 3] = 1.0
    for i, t in enumerate(tiles):
        r, c = divmod(i, columns)
        y0 = H - gap - (r + 1) * (th + gap) + gap  # Blender rows start at the bottom
        x0 = gap + c * (tw + gap)
        sheet[y0:y0 + th, x0:x0 + tw] = t
        sheet[y0:y0 + th, x0:x0 + tw, 3] = 1.0
    img = bpy.data.images.new("lucent_contact_sheet", W, H, alpha=True)
    try:
        img.pixels.foreach_set(sheet.ravel())
        img.filepath_raw = dest
        img.file_format = "PNG"
        img.save()
    finally:
        bpy.data.images.remove(img)
    return dest
