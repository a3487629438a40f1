#!/usr/bin/env python3
"""Per-stage milliseconds of one bake frame, CPU backend against GPU backend, in the same run.

Usage (from the repository root, with /usr/bin/python3):
    bench/bench_gpu.py [--build build/native] [--res 64 128 256] [--meshes bunny dragon_100k]
                       [--repeat 3] [--budget 540] [--markdown out.md]

It prints one markdown table (and writes it with --markdown): for every mesh and resolution the
minimum over --repeat runs of each stage's time as the bake reports it ('times'), for backend='cpu'
and backend='gpu', plus the GL device string and the machine. The GPU backend is warmed up once per
configuration first (shader compilation and buffer creation are not frame costs); that warm-up is
an untimed parity check with the volumes (identical grids, reachability, path values). --budget stops
starting new configurations after that many seconds, so one call fits a 10-minute device slot; the
configurations left out are listed. Parity of the two backends is checked on the way (max relative
difference of the sampled radiance) so a fast wrong answer cannot pass unnoticed.

On the GPU backend every stage runs in GLSL (docs/gpu.md): voxelize (parity, voxelize_*.comp;
its time includes reading the flags back for the result, which this uniform scene does after the
point values), medium (medium.comp), rsm (rsm_raster.comp, plus the host's view set-up), inject
(rsm_inject.comp and seeds.comp), solve, radiance and sample. LUCENT_GPU_TRACE=1 in the
environment prints each solve's passes and each bake's read-backs (of the voxel flags, of the
relaxation's counter) to stderr."""

import argparse
import glob
import os
import platform
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "python"))
from conftest import bake_kw, read_ply  # noqa: E402

STAGES = ["voxelize_ms", "medium_ms", "rsm_ms", "inject_ms", "solve_ms", "radiance_ms", "sample_ms", "total_ms"]


def load(build):
    for d in (os.path.join(build, "native"), build):
        if glob.glob(os.path.join(d, "lucent_native*.so")):
            sys.path.insert(0, os.path.abspath(d))
            import lucent_native
            return lucent_native
    sys.exit(f"lucent_native not found under {build}")


def machine():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    gpu = ""
    try:
        gpu = subprocess.run(["nvidia-smi", "--query-gpu=name,driver_version", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs" + (f"; {gpu}" if gpu else "")


def scene(v):
    ext = float((v.max(0) - v.min(0)).max())
    lights = [{"type": "SUN", "direction": [0.3, -1.0, 0.2], "strength": 3.0}]
    media = {"sigma_t": [40 / ext, 60 / ext, 90 / ext], "ior": 1.4}
    return lights, media


def run(ln, v, t, res, backend, repeat):
    lights, media = scene(v)
    best = {k: float("inf") for k in STAGES}
    out = None
    for _ in range(repeat):
        out = bake_kw(ln, v, t, lights, media=media, resolution=res, backend=backend)
        for k in STAGES:
            best[k] = min(best[k], out["times"][k])
    return best, np.asarray(out["radiance"]), out["grid"].shape


def check_parity(ln, v, t, res):
    """One untimed bake per backend with the volumes: are the grids identical, how many voxels are
    reachable on one side only, and how far apart are the path values (docs/gpu.md tolerances)."""
    lights, media = scene(v)
    r = {b: bake_kw(ln, v, t, lights, media=media, resolution=res, backend=b, return_volume=True)
         for b in ("gpu", "cpu")}
    same = all(np.array_equal(np.asarray(getattr(r["cpu"]["grid"], k)), np.asarray(getattr(r["gpu"]["grid"], k)))
               for k in ("solid", "surface"))
    pc, pg = np.asarray(r["cpu"]["paths"]), np.asarray(r["gpu"]["paths"])
    fc, fg = np.isfinite(pc), np.isfinite(pg)
    both = fc & fg
    rel = float((np.abs(pg[both] - pc[both]) / np.maximum(np.abs(pc[both]), 1.0)).max()) if both.any() else 0.0
    return (f"grids identical {same}, reachable {int(fc.sum())}, on one side only {int((fc != fg).sum())}, "
            f"path max rel {rel:.1e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--res", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--meshes", nargs="+", default=["bunny", "dragon_100k"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--budget", type=float, default=540.0, help="seconds; no new configuration after this")
    ap.add_argument("--mesh-dir", default=os.path.join(ROOT, "..", "shared", "meshes"))
    ap.add_argument("--markdown", default=None)
    a = ap.parse_args()
    ln = load(a.build)
    start = time.time()
    lines = [f"machine: {machine()}", f"GL: {ln.gpu_info()}", "",
             "| mesh | res | grid | backend | " + " | ".join(s[:-3] for s in STAGES) + " | max rel diff |",
             "|---|---|---|---|" + "---|" * len(STAGES) + "---|"]
    print("\n".join(lines), flush=True)
    skipped = []
    notes = []
    for name in a.meshes:
        v, t = read_ply(os.path.join(a.mesh_dir, name + ".ply"))
        for res in a.res:
            if time.time() - start > a.budget:
                skipped.append(f"{name} {res}")
                continue
            parity = check_parity(ln, v, t, res)  # also the GPU warm-up
            print(f"parity {name} {res}: {parity}", flush=True)
            notes.append(f"- {name} {res}: {parity}")
            cpu, rc, shape = run(ln, v, t, res, "cpu", a.repeat)
            gpu, rg, _ = run(ln, v, t, res, "gpu", a.repeat)
            diff = float((np.abs(rg - rc) / np.maximum(np.abs(rc), 1e-6)).max()) if rc.size else 0.0
            grid = "x".join(map(str, shape))
            for b, r in (("cpu", cpu), ("gpu", gpu)):
                row = f"| {name} | {res} | {grid} | {b} | " + " | ".join(f"{r[k]:.1f}" for k in STAGES) + \
                      f" | {diff:.1e} |"
                lines.append(row)
                print(row, flush=True)
    if notes:
        lines.append("\nparity (untimed bakes with return_volume, before the timed runs):")
        lines.extend(notes)
    if skipped:
        lines.append(f"\nnot run (over the {a.budget:.0f} s budget): " + ", ".join(skipped))
        print(lines[-1])
    lines.append(f"\nwall time {time.time() - start:.0f} s")
    print(lines[-1])
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
