"""Farm overhead per task against bake time, on the local one-node Slurm (docs/farm.md).

    make bench-farm        # or: LUCENT_BUILD=build /usr/bin/python3 bench/farm_overhead.py [--res 64,128]

For each resolution it bakes the demo scene's 24 frames once in one process, then as Slurm job
arrays of 1, 2, 4, 8 and 24 chunks (fresh output folders, so nothing is reused), and reads what
every task recorded (farm.py's DIR/farm/tasks/chunk_K.json: the task's wall time and the CLI's
summary). Per task:

    overhead = task wall - bake loop      (Blender start, .blend load, add-on, checks, summary)
    warm-up  = first frame - median frame (what the first frame of a process costs extra)
    queue    = task start - submit        (the scheduler's latency; seconds, on an idle cluster)

Writes bench/farm_results.md and bench/farm_results.json. Needs root (slurm_local.sh).
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("LUCENT_BUILD", os.path.join(REPO, "build"))
ADDON = os.path.join(BUILD, "addon", "lucent")
SLURM = os.path.join(REPO, "tests", "farm", "slurm_local.sh")
BLENDER = ["env", "-u", "DISPLAY", "-u", "WAYLAND_DISPLAY", "EGL_PLATFORM=surfaceless", "blender", "-b"]
FLAGS = ["--factory-startup", "-noaudio", "--python-exit-code", "1"]
FRAMES = 24

sys.path.insert(0, ADDON)
import farm  # noqa: E402 - the add-on's farm module, from the build


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} -> {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    return p


def save_demo(path):
    script = path + ".py"
    with open(script, "w") as f:
        f.write(f"import sys, bpy, addon_utils\nsys.path.insert(0, {os.path.dirname(ADDON)!r})\n"
                "addon_utils.enable('lucent', default_set=True, handle_error=None)\n"
                "from lucent import demo\ndemo.build_scene(bpy.context)\n"
                f"bpy.ops.wm.save_as_mainfile(filepath={path!r})\n")
    run(BLENDER + FLAGS + ["-P", script])


def one_process(blend, out, res):
    load = os.getloadavg()[0]
    t = time.time()
    p = run(BLENDER + [blend] + FLAGS + ["-P", os.path.join(ADDON, "cli.py"), "--", "--frames", f"1-{FRAMES}",
                                         "--out", out, "--resolution", str(res)])
    wall = time.time() - t
    s = json.loads([ln for ln in p.stdout.splitlines() if '"tool":"lucent-cli"' in ln][-1])
    return {"wall_s": round(wall, 2), "bake_s": s["bake_s"], "overhead_s": round(wall - s["bake_s"], 2),
            "blender_start_s": round(wall - s["wall_s"], 2), "cli_setup_s": round(s["wall_s"] - s["bake_s"], 2),
            "load": round((load + os.getloadavg()[0]) / 2, 1), **frame_times(s)}


def frame_times(summary):
    ms = [r["total_ms"] for r in summary["per_frame"]]
    med = statistics.median(ms[1:]) if len(ms) > 1 else ms[0]
    return {"frame_ms": round(med, 1), "warmup_ms": round(ms[0] - med, 1)}


def wait_gone(ids):
    while subprocess.run(["squeue", "-h", "-r", "-j", ",".join(ids)], capture_output=True, text=True).stdout.strip():
        time.sleep(0.2)


def farm_run(blend, out, res, chunks):
    load = os.getloadavg()[0]
    t0 = time.time()
    run(["/usr/bin/python3", os.path.join(ADDON, "farm.py"), "submit", blend, "--frames", f"1-{FRAMES}",
         "--chunks", str(chunks), "--out", out, "--resolution", str(res)])
    job = farm.load_job(out)
    sub = job["submissions"][-1]
    wait_gone([sub["array_job"], sub["finalize_job"]])
    makespan = time.time() - t0
    load = (load + os.getloadavg()[0]) / 2
    man = json.load(open(os.path.join(out, "farm", "manifest.json")))
    if not man["ok"]:
        raise RuntimeError(f"{out}: the farm bake failed: {man['missing']} {man['failed_chunks']}")
    tasks = []
    for k in range(1, chunks + 1):
        rec = farm.read_task_record(out, k)
        s = rec["summary"]
        wall = rec["end"] - rec["start"]
        tasks.append({"wall_s": wall, "bake_s": s["bake_s"], "overhead_s": wall - s["bake_s"],
                      "blender_start_s": wall - s["wall_s"], "cli_setup_s": s["wall_s"] - s["bake_s"],
                      "queue_s": rec["start"] - sub["time"], **frame_times(s)})

    def mean(key):
        return round(statistics.mean(t[key] for t in tasks), 2)

    return {"chunks": chunks, "frames_per_chunk": FRAMES / chunks, "makespan_s": round(makespan, 2),
            "task_wall_s": mean("wall_s"), "task_bake_s": mean("bake_s"), "task_overhead_s": mean("overhead_s"),
            "blender_start_s": mean("blender_start_s"), "cli_setup_s": mean("cli_setup_s"),
            "queue_first_s": round(min(t["queue_s"] for t in tasks), 2), "warmup_ms": mean("warmup_ms"),
            "frame_ms": mean("frame_ms"), "load": round(load, 1),
            "cpu_s": round(sum(t["wall_s"] for t in tasks), 2),
            "overhead_share": round(sum(t["overhead_s"] for t in tasks) / sum(t["wall_s"] for t in tasks), 3)}


def write_md(results, path):
    lines = ["# Farm overhead per task (bench/farm_overhead.py)", "",
             f"Measured {results['date']} on {results['machine']}: the local one-node Slurm of "
             "tests/farm/slurm_local.sh (1 CPU per task, so two tasks at a time), the demo scene (Suzanne, "
             f"2,012 points), frames 1-{FRAMES}, fresh output folders. Times in seconds unless marked.", ""]
    for res, r in results["runs"].items():
        one = r["one_process"]
        lines += [f"## Resolution {res}", "",
                  f"One process: {one['wall_s']} s wall, of which the bake loop {one['bake_s']} s (Blender's start "
                  f"{one['blender_start_s']} s, the CLI's set-up {one['cli_setup_s']} s); a frame "
                  f"{one['frame_ms']} ms (median), the first frame {one['warmup_ms']} ms more; load {one['load']}.", "",
                  "| chunks | frames/chunk | makespan | task wall | task bake | task overhead (start + set-up) "
                  "| overhead share | first-frame extra (ms) | queue (first task) | load |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for f in r["farm"]:
            lines.append(f"| {f['chunks']} | {f['frames_per_chunk']:g} | {f['makespan_s']} | {f['task_wall_s']} | "
                         f"{f['task_bake_s']} | {f['task_overhead_s']} ({f['blender_start_s']} + {f['cli_setup_s']}) | "
                         f"{100 * f['overhead_share']:.0f}% | "
                         f"{f['warmup_ms']} | {f['queue_first_s']} | {f['load']} |")
        lines.append("")
    lines += ["Columns: *makespan*, submit to the finalize job's end; *task wall*, the batch script's time around "
              "Blender; *task bake*, the CLI's bake loop (`bake_s`); *task overhead*, the difference (Blender's start, "
              "loading the .blend and Python up to cli.py's main: *start*; then enabling the add-on, the checks before "
              "the first frame and the summary: *set-up*), means over the tasks; *overhead share*, the summed "
              "overheads over the summed task walls; *first-frame extra*, "
              "how much longer the first frame of a process takes than the median one (it is counted in the bake, "
              "but it is paid once per task too; 0 where a chunk has one frame, with nothing to compare); *load*, the "
              "machine's 1-minute load average during the run (it "
              "has 2 cores, shared with other work: the times grow with it).", ""]
    lines += advice(results)
    with open(path, "w") as f:
        f.write("\n".join(lines))


def advice(results):
    """Frames per chunk for a given overhead share: a task costs O + k t (O its fixed cost, the
    overhead and the first frame's extra; t a frame), so the share O / (O + k t) <= s needs
    k >= O (1 - s) / (s t)."""
    lines = ["## Chunk-size advice from these numbers", "",
             "A task costs a fixed *O* (its overhead plus the first frame's extra) and *t* per frame, so *k* frames "
             "per chunk spend the share O / (O + k t) on overhead; at most *s* needs k >= O (1 - s) / (s t). "
             "*O* is the mean over the runs with at least 3 frames per chunk, *t* the median frame of those runs.",
             "", "| resolution | O (s) | t (s) | k for 10% | k for 5% | seconds of baking per chunk for 5% |",
             "|---:|---:|---:|---:|---:|---:|"]
    for res, r in results["runs"].items():
        runs = [f for f in r["farm"] if f["frames_per_chunk"] >= 3]
        o = statistics.mean(f["task_overhead_s"] + f["warmup_ms"] / 1e3 for f in runs)
        t = statistics.median(f["frame_ms"] for f in runs) / 1e3
        k10, k5 = (int(-(-o * (1 - sh) // (sh * t))) for sh in (0.10, 0.05))
        lines.append(f"| {res} | {o:.1f} | {t:.2f} | {k10} | {k5} | {k5 * t:.0f} |")
    lines += ["", "The fixed cost is about the same at any resolution (Blender's start dominates it, and it grows "
              "with the machine's load); a frame's time grows with the resolution, so the frames per chunk fall as "
              "the resolution rises. On a cluster, take *O* and *t* from one task's record "
              "(`DIR/farm/tasks/chunk_K.json`: `end - start` against the summary's `bake_s` and `per_frame`) "
              "and size the rest of the chunks from them; see docs/farm.md.", ""]
    return lines


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", default="64,128", help="resolutions, comma-separated")
    ap.add_argument("--chunks", default="1,2,4,8,24")
    ap.add_argument("--from-json", action="store_true", help="rewrite farm_results.md from farm_results.json")
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    if a.from_json:
        with open(os.path.join(here, "farm_results.json")) as f:
            write_md(json.load(f), os.path.join(here, "farm_results.md"))
        return
    # A SIGTERM still stops the cluster (the finally below).
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    work = tempfile.mkdtemp(prefix="lucent-farm-bench-")
    slurm_dir = os.path.join(work, "slurm")
    run([SLURM, "start", slurm_dir])
    os.environ["SLURM_CONF"] = os.path.join(slurm_dir, "slurm.conf")
    try:
        blend = os.path.join(work, "scene.blend")
        save_demo(blend)
        results = {"date": time.strftime("%Y-%m-%d"), "machine": f"{os.cpu_count()} cores, Debian 12", "runs": {}}
        for res in (int(x) for x in a.res.split(",")):
            r = {"one_process": one_process(blend, os.path.join(work, f"one_{res}"), res), "farm": []}
            for n in (int(x) for x in a.chunks.split(",")):
                r["farm"].append(farm_run(blend, os.path.join(work, f"farm_{res}_{n}"), res, n))
                print(res, r["farm"][-1], flush=True)
            results["runs"][str(res)] = r
    finally:
        run([SLURM, "stop", slurm_dir])
    with open(os.path.join(here, "farm_results.json"), "w") as f:
        json.dump(results, f, indent=1)
    write_md(results, os.path.join(here, "farm_results.md"))
    print(open(os.path.join(here, "farm_results.md")).read())


if __name__ == "__main__":
    main()
