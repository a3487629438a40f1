"""Bake on a Slurm cluster: one job array of CLI chunks and a finalize job (docs/farm.md).

    python3 build/addon/lucent/farm.py submit shot.blend --frames 1-2000 --chunks 50 --out /shared/bake \\
        [--resolution 256] [--partition P] [--time 2:00:00] [--cpus 4] [--mem 6G]
    python3 build/addon/lucent/farm.py status|cancel|finalize /shared/bake
    python3 build/addon/lucent/farm.py resubmit --failed /shared/bake

submit writes DIR/farm/chunks.sbatch, an array job whose task i runs cli.py --chunk (i+1)/N (the
CLI's chunks are 1-based), and DIR/farm/finalize.sbatch, which runs `farm.py finalize` once every
task succeeded (afterok). The cache files are written by the CLI, each to a temporary name renamed
into place, and a frame counts only once its manifest is in (cache.py): a task that the scheduler
kills leaves no frame that looks complete. Each task also records its exit status and the CLI's
summary in DIR/farm/tasks/chunk_K.json, by rename, so that resubmit and finalize read a whole file
or none. What is done is judged from the cache itself, never from the scheduler alone: a chunk is
complete when every one of its frames verifies.

Plain Python: no bpy and no Blender here, so it submits from a login node. finalize imports the
cache format functions (cache.py, beside this file), which need numpy.
"""

import argparse
import json
import os
import shlex
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
if __package__:
    from . import files
    from . import frames as frame_ranges
else:  # run as a script (python3 farm.py ...): the add-on's bpy-free modules lie beside it
    sys.path.insert(0, HERE)
    import files  # noqa: E402
    import frames as frame_ranges  # noqa: E402
FARM_DIR = "farm"   # DIR/farm: the job's scripts, task records, logs and the final manifest
JOB_FILE = "job.json"
FORMAT = 1

# Memory per task (the memory guard, docs/farm.md). The engine refuses a bake whose grid needs more
# than its budget (the add-on preference, 2 GiB by default) before allocating anything; a task
# needs that much at most, plus what Blender holds with the add-on and the scene loaded.
BLENDER_BASE_BYTES = 512 << 20        # measured ~270 MiB RSS for the demo scene; leaves room
DEFAULT_BUDGET_BYTES = 2048 << 20     # preferences.DEFAULTS['memory_budget_mb']
# Bytes per voxel of the bake, as lucent::bake checks them (native/src/bake.cpp): two flags and
# the mask, a medium id, then per channel sigma, seeds, paths, radiance (float) and the irradiance
# sum (double); a returned volume (--vdb) adds two floats per channel.
BAKE_BYTES_PER_VOXEL = 3 + 4 + 3 * (4 * 4 + 8)
VDB_BYTES_PER_VOXEL = 3 * 8


class FarmError(Exception):
    """A farm command that cannot go on; the message says why."""


# ---------------------------------------------------------------------------------------------
# The chunk plan: the same frames and parts as the CLI (sequence.parse_frames, chunk_frames).

def parse_frames(text):
    """'1-24', '5', '1-10,20-24' -> sorted unique frames (frames.parse_frames). Raises FarmError."""
    try:
        return frame_ranges.parse_frames(text)
    except frame_ranges.FrameRangeError as e:
        raise FarmError(str(e)) from None


def chunk_plan(frames, n):
    """The N contiguous, near-equal parts of frames that cli.py --chunk K/N bakes, K = 1..N.

    Returns a list of N frame lists (sequence.chunk_frames: part K is frames[(K-1)m/N : Km/N]).
    Raises FarmError when a part would be empty (more chunks than frames).
    """
    m = len(frames)
    if not 1 <= n <= m:
        raise FarmError(f"--chunks must be in [1, {m}] for {m} frames, got {n}")
    return [frame_ranges.part(frames, k, n) for k in range(1, n + 1)]


def ranges(frames):
    """[1, 2, 3, 7, 9, 10] -> '1-3,7,9-10' (how messages name frames)."""
    out, frames = [], sorted(frames)
    i = 0
    while i < len(frames):
        j = i
        while j + 1 < len(frames) and frames[j + 1] == frames[j] + 1:
            j += 1
        out.append(str(frames[i]) if i == j else f"{frames[i]}-{frames[j]}")
        i = j + 1
    return ",".join(out)


def task_memory(resolution=None, vdb=False, budget=DEFAULT_BUDGET_BYTES):
    """Slurm --mem for one task, in MiB: Blender's own footprint plus what the bake can take.

    With a resolution, the bake's worst case, a cubic grid of (R+2)^3 voxels (one voxel of margin
    on each side), in colour; never more than the engine's memory budget, which it refuses past.
    """
    need = budget
    if resolution:
        voxels = (int(resolution) + 2) ** 3
        need = min(budget, voxels * (BAKE_BYTES_PER_VOXEL + (VDB_BYTES_PER_VOXEL if vdb else 0)))
    mib = (BLENDER_BASE_BYTES + need + (1 << 20) - 1) >> 20
    return int(-(-mib // 64) * 64)  # whole 64 MiB


# ---------------------------------------------------------------------------------------------
# Files in DIR/farm, each written whole or not at all.

def _atomic_write_text(path, text):
    """Writes text whole or not at all (files.atomic_write)."""
    files.atomic_write(path, lambda f: f.write(text.encode()))


def farm_dir(out):
    return os.path.join(os.path.abspath(out), FARM_DIR)


def load_job(out):
    path = os.path.join(farm_dir(out), JOB_FILE)
    try:
        with open(path) as f:
            job = json.load(f)
    except (OSError, ValueError) as e:
        raise FarmError(f"no farm job in '{out}' ({path}: {e})") from None
    if job.get("format") != FORMAT:
        raise FarmError(f"{path}: unknown format {job.get('format')!r}")
    return job


def save_job(job):
    _atomic_write_text(os.path.join(farm_dir(job["out"]), JOB_FILE), json.dumps(job, indent=1) + "\n")


def task_record_path(out, k):
    return os.path.join(farm_dir(out), "tasks", f"chunk_{k}.json")


def read_task_record(out, k):
    """The record the K-th chunk's task wrote when it ended (rc, timings, the CLI's summary), or None."""
    try:
        with open(task_record_path(out, k)) as f:
            rec = json.load(f)
        return rec if isinstance(rec, dict) else None
    except (OSError, ValueError):
        return None


# ---------------------------------------------------------------------------------------------
# Batch scripts.

def _q(s):
    return shlex.quote(str(s))


def _sbatch_lines(opts):
    lines = []
    for key in ("partition", "time", "account", "qos"):
        if opts.get(key):
            lines.append(f"#SBATCH --{key}={opts[key]}")
    return lines


def chunk_script(job):
    """The job array's batch script: task i bakes chunk i+1 of N with cli.py into job['out']."""
    s, fd = job["sbatch"], farm_dir(job["out"])
    blend = [] if job["demo"] else [job["blend"]]
    cli_args = ["--frames", job["frames"], "--out", job["out"]] + job["cli_args"]
    blender = [job["blender"], "-b"] + blend + ["--factory-startup", "-noaudio", "--python-exit-code", "1",
                                                  "-P", os.path.join(job["addon"], "cli.py"), "--"]
    if job["demo"]:
        cli_args = ["--demo"] + cli_args
    n = job["chunks"]
    return "\n".join([
        "#!/bin/bash",
        f"#SBATCH --job-name={job['name']}",
        f"#SBATCH --array=0-{n - 1}",
        f"#SBATCH --output={fd}/logs/chunk_%a_%A.log",
        f"#SBATCH --chdir={job['out']}",
        f"#SBATCH --cpus-per-task={s['cpus']}",
        f"#SBATCH --mem={s['mem_mb']}M",
        *_sbatch_lines(s),
        "# Written by lucent farm (farm.py submit); resubmit reruns it with --array=<the failed indices>.",
        "set -u -o pipefail",
        f"N={n}",
        "K=$((SLURM_ARRAY_TASK_ID + 1))  # the CLI's chunks are 1-based",
        f"TASKS={_q(fd + '/tasks')}",
        'mkdir -p "$TASKS"',
        'tmp="$TASKS/.chunk_$K.$SLURM_JOB_ID"',
        "# The engine's threads follow the task's CPUs (results do not depend on the thread count).",
        'export OMP_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"',
        "# Blender loads libgomp before the add-on can set its wait policy: a passive wait keeps a",
        "# parallel region at microseconds when the node's other tasks hold the cores (docs/performance.md).",
        'export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"',
        "t0=$(date +%s.%N)",
        "# Headless: no display, surfaceless EGL for the GPU backend.",
        "env -u DISPLAY -u WAYLAND_DISPLAY EGL_PLATFORM=surfaceless \\",
        "  " + " ".join(_q(a) for a in blender) + " \\",
        "  " + " ".join(_q(a) for a in cli_args) + ' --chunk "$K/$N" | tee "$tmp.stdout"',
        "rc=${PIPESTATUS[0]}",
        "t1=$(date +%s.%N)",
        "# The CLI's summary is stdout's JSON line; the record is renamed into place whole.",
        "summary=$(grep '\"tool\":\"lucent-cli\"' \"$tmp.stdout\" | tail -n 1)",
        "printf '{\"chunk\":%d,\"chunks\":%d,\"index\":%d,\"job_id\":\"%s\",\"array_job_id\":\"%s\",\"node\":\"%s\","
        "\"rc\":%d,\"start\":%s,\"end\":%s,\"summary\":%s}\\n' \\",
        '  "$K" "$N" "$SLURM_ARRAY_TASK_ID" "$SLURM_JOB_ID" "${SLURM_ARRAY_JOB_ID:-}" "$(hostname -s)" "$rc" \\',
        '  "$t0" "$t1" "${summary:-null}" >"$tmp.json"',
        'mv -f "$tmp.json" "$TASKS/chunk_$K.json"',
        'rm -f "$tmp.stdout"',
        'exit "$rc"',
        ""])


def finalize_script(job):
    fd = farm_dir(job["out"])
    return "\n".join([
        "#!/bin/bash",
        f"#SBATCH --job-name={job['name']}-finalize",
        f"#SBATCH --output={fd}/logs/finalize_%j.log",
        f"#SBATCH --chdir={job['out']}",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --mem=512M",
        *_sbatch_lines({k: v for k, v in job["sbatch"].items() if k != "time"}),
        "#SBATCH --time=0:30:00",
        "# Written by lucent farm: verifies every frame and writes DIR/farm/manifest.json.",
        f"exec {_q(job['python'])} {_q(os.path.join(job['addon'], 'farm.py'))} finalize {_q(job['out'])}",
        ""])


# ---------------------------------------------------------------------------------------------
# Slurm.

def _run(cmd, check=True):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise FarmError(f"'{cmd[0]}' not found: is this a Slurm submit host?") from None
    if check and p.returncode != 0:
        raise FarmError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip() or p.stdout.strip()}")
    return p


def sbatch(script, *args):
    """Submits script with sbatch --parsable; returns the job id."""
    out = _run(["sbatch", "--parsable", *args, script]).stdout.strip()
    return out.split(";")[0]


def active_tasks(job):
    """{array index: state} of this job's array tasks still pending or running, and the finalize
    jobs still queued ({job id: state}). squeue shows only unfinished jobs."""
    ids = [s["array_job"] for s in job["submissions"]] + [s["finalize_job"] for s in job["submissions"]]
    if not ids:
        return {}, {}
    p = _run(["squeue", "-h", "-r", "-j", ",".join(ids), "-o", "%i|%T"], check=False)
    if p.returncode != 0 and "Invalid job id" not in p.stderr:
        raise FarmError(f"squeue failed: {p.stderr.strip()}")
    arrays = {s["array_job"] for s in job["submissions"]}
    tasks, finals = {}, {}
    for line in p.stdout.split():
        jid, _, state = line.partition("|")
        base, _, idx = jid.partition("_")
        if base in arrays and idx.isdigit():
            tasks[int(idx)] = state
        elif base not in arrays:
            finals[jid] = state
    return tasks, finals


def scheduler_states(job):
    """{job id: (state, exit code)} from sacct where accounting runs, else from scontrol (which
    remembers finished jobs for MinJobAge). Only for status: resubmit judges by the cache."""
    ids = [s["array_job"] for s in job["submissions"]] + [s["finalize_job"] for s in job["submissions"]]
    states = {}
    p = _run(["sacct", "-n", "-P", "-X", "-j", ",".join(ids), "-o", "JobID,State,ExitCode"], check=False)
    if p.returncode == 0 and p.stdout.strip():
        for line in p.stdout.splitlines():
            parts = line.split("|")
            if len(parts) == 3:
                states[parts[0]] = (parts[1].split()[0], parts[2])
        return states
    for jid in ids:
        p = _run(["scontrol", "-o", "show", "job", jid], check=False)
        for line in p.stdout.splitlines():
            f = dict(kv.split("=", 1) for kv in line.split() if "=" in kv)
            name = f.get("JobId", "")
            if f.get("ArrayJobId") and f.get("ArrayTaskId", "").isdigit():
                name = f"{f['ArrayJobId']}_{f['ArrayTaskId']}"
            states[name] = (f.get("JobState", "?"), f.get("ExitCode", "?"))
    return states


# ---------------------------------------------------------------------------------------------
# Verification: what the cache holds.

def _cache():
    """cache.py's format functions (no bpy at import), from the add-on folder beside this file."""
    if HERE not in sys.path:
        sys.path.insert(0, HERE)
    import cache  # noqa: E402 - the add-on's file format, importable without Blender

    return cache


def verify_frames(out, frames):
    """Checks each frame's manifest and every object file it names (cache.lookup: the file reads,
    its hash agrees with the manifest, the radiance is finite). Returns (ok, missing, corrupt) as
    {frame: manifest}, [frames], [(frame, object, status)]."""
    cache = _cache()
    ok, missing, corrupt = {}, [], []
    for f in frames:
        doc = cache.read_manifest(out, f)
        if doc is None:
            missing.append(f)
            continue
        bad = [(f, name, status) for name in sorted(doc["objects"])
               for status in [cache.lookup(out, name, f)[1]] if status != "hit"]
        if bad or not doc["objects"]:
            corrupt.extend(bad or [(f, None, "empty")])
        else:
            ok[f] = doc
    return ok, missing, corrupt


def _frames_of(job, k):
    a, b = job["plan"][k - 1]
    return [f for f in parse_frames(job["frames"]) if a <= f <= b]


def sweep_temporaries(out):
    """Removes the temporary files of writes that a killed task never renamed (cache.py's
    .tmp-*.part, a task's .chunk_K.<job> files). Only call it when no
    task of the job runs: a live task's temporary file is about to become a frame."""
    removed = 0
    for top in ("frames", "objects", FARM_DIR):
        for root, _, names in os.walk(os.path.join(out, top)):
            for n in names:
                if ".tmp-" in n or n.startswith(".chunk_"):
                    try:
                        os.unlink(os.path.join(root, n))
                        removed += 1
                    except OSError:
                        pass
    return removed


# ---------------------------------------------------------------------------------------------
# Commands.

def cmd_submit(a):
    frames = parse_frames(a.frames)
    plan = chunk_plan(frames, a.chunks)
    out = os.path.abspath(a.out)
    if any(c.isspace() for c in out):
        # #SBATCH lines (--output, --chdir) are not parsed by a shell: a blank would split the path.
        raise FarmError(f"the output folder may not contain blanks: {out!r}")
    if not a.demo:
        if not a.blend or not os.path.isfile(a.blend):
            raise FarmError(f"no such .blend: {a.blend!r} (or pass --demo)")
    if os.path.exists(os.path.join(farm_dir(out), JOB_FILE)):
        if not a.force:
            raise FarmError(f"'{out}' already holds a farm job; use status/resubmit, or --force to start over")
        old = load_job(out)
        if old["submissions"] and not a.dry_run and any(active_tasks(old)):
            raise FarmError(f"'{out}' holds a farm job that is still queued or running: farm.py cancel {out} first")
    cli_args = []
    if a.resolution:
        cli_args += ["--resolution", str(a.resolution)]
    if a.backend:
        cli_args += ["--backend", a.backend]
    if a.objects:
        cli_args += ["--objects", a.objects]
    if a.vdb:
        cli_args.append("--vdb")
    if a.exr:
        cli_args.append("--exr")
    mem = a.mem or f"{task_memory(a.resolution, a.vdb)}"
    job = {"format": FORMAT, "name": a.name or f"lucent-{os.path.basename(out)}", "out": out,
           "blend": None if a.demo else os.path.abspath(a.blend), "demo": bool(a.demo), "frames": a.frames,
           "chunks": a.chunks, "plan": [[p[0], p[-1]] for p in plan], "cli_args": cli_args,
           "blender": a.blender, "addon": os.path.abspath(a.addon), "python": a.python,
           "sbatch": {"cpus": a.cpus, "mem_mb": _mem_mb(mem), "partition": a.partition, "time": a.time,
                      "account": a.account, "qos": a.qos},
           "submissions": []}
    fd = farm_dir(out)
    for sub in ("logs", "tasks"):
        os.makedirs(os.path.join(fd, sub), exist_ok=True)
    for k in range(1, a.chunks + 1):  # a fresh job: no record of an earlier one counts
        try:
            os.unlink(task_record_path(out, k))
        except OSError:
            pass
    _atomic_write_text(os.path.join(fd, "chunks.sbatch"), chunk_script(job))
    _atomic_write_text(os.path.join(fd, "finalize.sbatch"), finalize_script(job))
    if a.dry_run:
        save_job(job)
        print(os.path.join(fd, "chunks.sbatch"))
        return 0
    _submit(job, list(range(a.chunks)), after=[])
    sub = job["submissions"][-1]
    print(f"lucent farm: submitted {len(frames)} frames in {a.chunks} chunks: array job {sub['array_job']}, "
          f"finalize job {sub['finalize_job']} (afterok); status: farm.py status {out}")
    return 0


def _mem_mb(text):
    """'6G', '900M', '2048' (MiB) -> MiB."""
    t = str(text).strip().upper()
    mult = {"K": 1 / 1024, "M": 1, "G": 1024, "T": 1024 * 1024}
    try:
        if t[-1] in mult:
            return max(1, int(float(t[:-1]) * mult[t[-1]]))
        return int(t)
    except (ValueError, IndexError):
        raise FarmError(f"bad --mem '{text}' (use e.g. 900M or 6G)") from None


def _submit(job, indices, after):
    """Submits the array for indices (0-based) and a finalize job that runs once they and the
    still-running tasks in after ('<array>_<i>') succeed; records both in DIR/farm/job.json."""
    fd = farm_dir(job["out"])
    array = ",".join(str(i) for i in indices)
    t_submit = time.time()
    array_id = sbatch(os.path.join(fd, "chunks.sbatch"), f"--array={array}")
    deps = ":".join([array_id] + after)
    try:
        final_id = sbatch(os.path.join(fd, "finalize.sbatch"), f"--dependency=afterok:{deps}",
                          "--kill-on-invalid-dep=yes")
    except FarmError:
        _run(["scancel", array_id], check=False)
        raise
    job["submissions"].append({"array_job": array_id, "indices": indices, "finalize_job": final_id,
                               "after": after, "time": t_submit})
    save_job(job)


def _chunk_table(job):
    frames = parse_frames(job["frames"])
    ok, missing, corrupt = verify_frames(job["out"], frames)
    active, finals = active_tasks(job)
    rows = []
    for k in range(1, job["chunks"] + 1):
        fr = _frames_of(job, k)
        rec = read_task_record(job["out"], k)
        done = sum(f in ok for f in fr)
        if k - 1 in active:
            state = active[k - 1].lower()
        elif rec is not None and rec.get("rc") == 0 and done == len(fr):
            state = "done"
        else:
            state = "failed"
        rows.append({"chunk": k, "index": k - 1, "frames": [fr[0], fr[-1]], "cached": done, "count": len(fr),
                     "state": state, "rc": None if rec is None else rec.get("rc")})
    return rows, ok, missing, corrupt, finals


def cmd_status(a):
    job = load_job(a.out)
    rows, ok, missing, corrupt, finals = _chunk_table(job)
    sched = scheduler_states(job)
    last = job["submissions"][-1] if job["submissions"] else None
    report = {"out": job["out"], "frames": len(parse_frames(job["frames"])), "cached": len(ok), "chunks": rows,
              "missing": ranges(missing), "corrupt": [list(c) for c in corrupt], "finalize": None,
              "scheduler": {k: list(v) for k, v in sched.items()}}
    if last:
        fid = last["finalize_job"]
        report["finalize"] = {"job": fid, "state": finals.get(fid) or sched.get(fid, ("gone", ""))[0]}
    man = os.path.join(farm_dir(job["out"]), "manifest.json")
    if os.path.exists(man):
        with open(man) as f:
            report["manifest_ok"] = json.load(f).get("ok")
    if a.json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"{job['out']}: {len(ok)}/{report['frames']} frames cached" +
          (f", missing {report['missing']}" if missing else ""))
    for r in rows:
        print(f"  chunk {r['chunk']:>3}/{job['chunks']} (index {r['index']}) frames {r['frames'][0]}-{r['frames'][1]}: "
              f"{r['cached']}/{r['count']} cached, {r['state']}" + (f", exit {r['rc']}" if r["rc"] else ""))
    if report["finalize"]:
        print(f"  finalize job {report['finalize']['job']}: {report['finalize']['state'].lower()}")
    return 0


def cmd_cancel(a):
    job = load_job(a.out)
    ids = [s["array_job"] for s in job["submissions"]] + [s["finalize_job"] for s in job["submissions"]]
    if ids:
        _run(["scancel", *ids], check=False)
    print(f"lucent farm: cancelled {', '.join(ids) or 'nothing'}")
    return 0


def cmd_resubmit(a):
    if not a.failed:
        raise FarmError("resubmit needs --failed (only the chunks that failed are submitted again)")
    job = load_job(a.out)
    rows, _, _, _, finals = _chunk_table(job)
    failed = [r["index"] for r in rows if r["state"] == "failed"]
    if not failed:
        print("lucent farm: no failed chunk to resubmit")
        return 0
    # The finalize jobs of earlier submissions wait on a task that failed: they can never run.
    stale = [s["finalize_job"] for s in job["submissions"] if s["finalize_job"] in finals]
    if stale:
        _run(["scancel", *stale], check=False)
    running = [_owner(job, r["index"]) for r in rows if r["state"] not in ("done", "failed")]
    _submit(job, failed, after=running)
    sub = job["submissions"][-1]
    print(f"lucent farm: resubmitted array indices {','.join(map(str, failed))} "
          f"(chunks {','.join(str(i + 1) for i in failed)}) as job {sub['array_job']}, "
          f"finalize job {sub['finalize_job']}")
    return 0


def _owner(job, index):
    """'<array job>_<index>': the latest submission that holds index."""
    for s in reversed(job["submissions"]):
        if index in s["indices"]:
            return f"{s['array_job']}_{index}"
    raise FarmError(f"index {index} was never submitted")


def cmd_finalize(a):
    """Verifies every frame, merges the chunks' summaries into DIR/farm/manifest.json, and exits 1
    naming the missing or corrupt frames and the chunks that failed."""
    job = load_job(a.out)
    out = job["out"]
    frames = parse_frames(job["frames"])
    in_job = bool(os.environ.get("SLURM_JOB_ID"))
    try:
        busy = bool(active_tasks(job)[0])
    except FarmError:
        busy = not in_job  # no squeue: only the finalize job knows the array is over (afterok)
    swept = 0 if busy else sweep_temporaries(out)
    ok, missing, corrupt = verify_frames(out, frames)
    chunks, per_frame, totals, warnings, objects = [], [], {}, [], set()
    for k in range(1, job["chunks"] + 1):
        rec = read_task_record(out, k) or {}
        s = rec.get("summary") or {}
        fr = _frames_of(job, k)
        bad = [f for f in fr if f not in ok]
        chunks.append({"chunk": k, "frames": [fr[0], fr[-1]], "rc": rec.get("rc"), "job_id": rec.get("job_id"),
                       "array_job_id": rec.get("array_job_id"),
                       "node": rec.get("node"), "wall_s": round(rec["end"] - rec["start"], 3) if rec else None,
                       "bake_s": s.get("bake_s"), "cli_wall_s": s.get("wall_s"), "missing": ranges(bad)})
        per_frame.extend(s.get("per_frame", []))
        for key, v in s.get("stage_totals_ms", {}).items():
            totals[key] = round(totals.get(key, 0.0) + v, 3)
        warnings.extend(w for w in s.get("warnings", []) if w not in warnings)
        objects.update(s.get("objects", []))
    # A chunk failed when a frame of it is missing, or when its task said so; no record (a task
    # killed, or a scheduler that runs the CLI itself, as Flamenco) counts by its frames alone.
    failed = [c["chunk"] for c in chunks if c["missing"] or c["rc"] not in (0, None)]
    manifest = {"ok": not missing and not corrupt, "out": out, "blend": job["blend"], "frames": job["frames"],
                "count": len(frames), "cached": len(ok), "missing": ranges(missing),
                "corrupt": [{"frame": f, "object": o, "status": st} for f, o, st in corrupt],
                "failed_chunks": failed, "objects": sorted(objects),
                "cache": {str(f): {n: {"hash": e["hash"], "file": e["file"], "num_points": e["num_points"]}
                                   for n, e in sorted(doc["objects"].items())} for f, doc in sorted(ok.items())},
                "chunks": chunks, "per_frame": sorted(per_frame, key=lambda r: r.get("frame", 0)),
                "stage_totals_ms": totals, "warnings": warnings, "temporaries_removed": swept}
    _atomic_write_text(os.path.join(farm_dir(out), "manifest.json"), json.dumps(manifest, indent=1) + "\n")
    if not manifest["ok"]:
        what = []
        if missing:
            what.append(f"missing frames {ranges(missing)}")
        if corrupt:
            what.append("corrupt " + ", ".join(f"frame {f} ({o}: {st})" for f, o, st in corrupt))
        if failed:
            what.append(f"failed chunks {','.join(map(str, failed))} (array indices "
                        f"{','.join(str(c - 1) for c in failed)}); run farm.py resubmit --failed {out}")
        print(f"lucent farm: error: {'; '.join(what)}", file=sys.stderr)
        return 1
    print(f"lucent farm: all {len(frames)} frames verified in {out}; manifest {farm_dir(out)}/manifest.json")
    return 0


def cmd_flamenco(a):
    """Writes the Flamenco 3 job type (farm_flamenco.js) with the Workers' add-on folder and Python."""
    with open(os.path.join(HERE, "farm_flamenco.js")) as f:
        text = f.read()
    text = text.replace('"@ADDON@"', json.dumps(os.path.abspath(a.addon))).replace('"@PYTHON@"', json.dumps(a.python))
    if a.output == "-":
        sys.stdout.write(text)
    else:
        _atomic_write_text(os.path.abspath(a.output), text)
        print(f"lucent farm: wrote the Flamenco job type 'Lucent Bake' to {a.output}")
    return 0


# ---------------------------------------------------------------------------------------------
# Command line.

def make_parser():
    p = argparse.ArgumentParser(prog="farm.py", description="Bake Lucent on a Slurm cluster (docs/farm.md).")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("submit", help="write the batch scripts and submit the job array and its finalize job")
    s.add_argument("blend", nargs="?", help="the .blend (on a filesystem every node sees)")
    s.add_argument("--demo", action="store_true", help="bake the CLI's demo scene instead of a .blend")
    s.add_argument("--frames", required=True, help="A-B, A or A-B,C-D, as the CLI")
    s.add_argument("--chunks", type=int, required=True, help="N: the array's size; task i bakes --chunk i+1/N")
    s.add_argument("--out", required=True, help="the shared output folder (the cache)")
    s.add_argument("--resolution", type=int, help="the CLI's --resolution (also sizes --mem)")
    s.add_argument("--backend", choices=("cpu", "gpu"))
    s.add_argument("--objects", help="the CLI's --objects")
    s.add_argument("--vdb", action="store_true")
    s.add_argument("--exr", action="store_true")
    s.add_argument("--partition")
    s.add_argument("--time", help="per task, Slurm's format (e.g. 2:00:00)")
    s.add_argument("--cpus", type=int, default=1, help="CPUs per task (the engine's threads)")
    s.add_argument("--mem", help="memory per task (default: Blender plus the bake's memory estimate)")
    s.add_argument("--account")
    s.add_argument("--qos")
    s.add_argument("--name", help="the Slurm job name (default: lucent-<out folder>)")
    s.add_argument("--blender", default="blender", help="Blender on the nodes (default: blender on PATH)")
    s.add_argument("--addon", default=HERE, help="the add-on folder on the nodes (default: this file's folder)")
    s.add_argument("--python", default=sys.executable or "python3", help="Python with numpy for the finalize job")
    s.add_argument("--dry-run", action="store_true", help="write the scripts and job.json, submit nothing")
    s.add_argument("--force", action="store_true", help="start a new job in a folder that holds one")
    for name, text in (("status", "chunks, frames cached, scheduler states"), ("cancel", "scancel every job"),
                       ("finalize", "verify every frame and write DIR/farm/manifest.json")):
        c = sub.add_parser(name, help=text)
        c.add_argument("out")
        if name == "status":
            c.add_argument("--json", action="store_true")
    fl = sub.add_parser("flamenco", help="write a Flamenco 3 job type of the same plan (not tested on Flamenco)")
    fl.add_argument("output", help="the .js to write, e.g. <manager>/scripts/lucent_bake.js ('-': stdout)")
    fl.add_argument("--addon", default=HERE, help="the add-on folder on the Workers (default: this file's folder)")
    fl.add_argument("--python", default=sys.executable or "python3", help="Python with numpy on the Workers")
    r = sub.add_parser("resubmit", help="submit again the array indices whose chunk failed")
    r.add_argument("--failed", action="store_true", required=True)
    r.add_argument("out")
    return p


COMMANDS = {"submit": cmd_submit, "status": cmd_status, "cancel": cmd_cancel, "resubmit": cmd_resubmit,
            "finalize": cmd_finalize, "flamenco": cmd_flamenco}


def main(argv=None):
    a = make_parser().parse_args(argv)
    try:
        return COMMANDS[a.command](a)
    except FarmError as e:
        print(f"lucent farm: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
