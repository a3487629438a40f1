#!/usr/bin/env python3
"""Cost of a world sampled into K suns (issue 14): K shadow maps per frame, batched against separate,
at K = 8, 32, 128, on the CPU core and on the GPU (GLSL) path. Writes bench/results_world.md.

    nice -n 15 /usr/bin/python3 bench/bench_world.py [--build build] [--repeat 5] [--meshes bunny dragon_100k]

CPU core (build/native/lucent_bench_rsm_batch, C++; no Python in the timed part): K render_rsm calls
against one render_rsm_batch for K suns spread over the sphere, the same texels (the program counts
them both), at 64 voxels, RSM factor 2 (the Preview preset), with the default threads and with one.
Medians over --repeat frames, the two alternating which goes first; wall time and the process's CPU
time (all threads). Then the whole frame as the engine runs it (lucent_native.bake, the
Diffusion model of the presets, K suns from environment.world_lights of a synthetic sky with a sun):
rsm_ms and total_ms, medians.
GPU path: lucent_native.bake(backend='gpu'). Its rasterizer (rsm_raster.comp) takes every light's
views in one dispatch set already, so "batched" is one bake with the K suns and "separate" the sum
over K bakes of one sun each. Its Diffusion bake times the maps and their sources as one job
(gpu_diffusion.cpp), so the rows compare rsm + sources (rsm_ms + inject_ms) on both backends. Here
the GL device is Mesa's llvmpipe, a CPU rasterizer: those rows measure the GLSL path, not a GPU.
Not part of `make test`.
"""

import argparse
import importlib.util
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'tests', 'python'))
from conftest import bake_kw, read_ply  # noqa: E402

_spec = importlib.util.spec_from_file_location('lucent_environment', os.path.join(ROOT, 'addon', 'environment.py'))
environment = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(environment)

KS = (8, 32, 128)


def load():
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def sky_suns(count):
    """K suns of a 128 x 64 sky gradient with one bright disc (the fidelity harness's kind of HDRI)."""
    d = environment.pixel_directions(64, 128)
    img = np.where(d[..., 2:3] > 0, 0.4 + 0.4 * d[..., 2:3], 0.05) * np.ones(3)
    img[d @ np.array([0.6, -0.5, 0.62]) > np.cos(np.radians(4.0))] = 60.0
    return [{k: v for k, v in li.items() if k != 'name'} for li in environment.world_lights(img, count)]


def cpu_core(build, mesh, repeat, threads):
    exe = os.path.join(build, 'native', 'lucent_bench_rsm_batch')
    out = subprocess.run([exe, mesh, '64', '2', str(repeat), str(threads), *map(str, KS)], capture_output=True,
                         text=True, check=True).stdout.split('\n')
    rows = []
    for line in out:
        f = line.split()
        if f and f[0] == 'K':
            k, sep, bat, ts, tb = int(f[1]), float(f[3]), float(f[5]), int(f[7]), int(f[8])
            assert ts == tb, line  # the same maps
            rows.append((k, sep, bat, ts, float(f[9]), float(f[10])))
    return out[0], rows


def frame(ln, v, t, lights, backend, repeat, media):
    times = [bake_kw(ln, v, t, lights, media=media, resolution=64, rsm_factor=2, model='diffusion',
                     backend=backend)['times'] for _ in range(repeat)]
    out = {k: statistics.median(x[k] for x in times) for k in ('rsm_ms', 'inject_ms', 'total_ms')}
    out['maps_ms'] = statistics.median(x['rsm_ms'] + x['inject_ms'] for x in times)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--build', default=os.path.join(ROOT, 'build'))
    ap.add_argument('--repeat', type=int, default=5)
    ap.add_argument('--gpu-repeat', type=int, default=3)
    ap.add_argument('--meshes', nargs='+', default=['bunny', 'dragon_100k'])
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results_world.md'))
    a = ap.parse_args()
    sys.path.insert(0, os.path.join(a.build, 'native'))
    import lucent_native as ln
    meshes = {m: os.path.join(a.build, 'native', 'test_meshes', f'{m}.ply') for m in a.meshes}
    lines = ['# World light: K suns, batched against separate shadow maps (issue 14)', '',
             f'`bench/bench_world.py` (its docstring says what is timed), '
             f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}, '
             f'{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs shared with other work; '
             f'GL: {ln.gpu_info()}.', f'Load average at the start: {load()}.', '',
             '## CPU core: K render_rsm against one render_rsm_batch (64 voxels, factor 2)', '',
             '| mesh | threads | K | separate ms/frame | batched ms/frame | separate ms/view | batched ms/view | '
             'speed-up (wall) | separate CPU ms/frame | batched CPU ms/frame | texels | load |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for name, path in meshes.items():
        for threads in (0, 1):
            head, rows = cpu_core(a.build, os.path.basename(path), a.repeat, threads)
            print(head, flush=True)
            for k, sep, bat, tx, sc, bc in rows:
                lines.append(f'| {name} | {threads or "default (2)"} | {k} | {sep:.1f} | {bat:.1f} | {sep / k:.2f} | '
                             f'{bat / k:.2f} | {sep / bat:.2f}x | {sc:.1f} | {bc:.1f} | {tx} | {load()} |')
                print(lines[-1], flush=True)
    lines += ['', '## Whole frame (lucent_native.bake, Diffusion, 64 voxels): the batched maps inside the engine', '',
              '| mesh | backend | K | rsm ms/frame | rsm + sources ms/frame | rsm + sources ms/view | '
              'separate: rsm + sources summed over K one-sun bakes | total ms/frame | load |',
              '|---|---|---|---|---|---|---|---|---|']
    for name, path in meshes.items():
        v, t = read_ply(path)
        ext = float((v.max(0) - v.min(0)).max())
        media = {'sigma_t': [40 / ext, 60 / ext, 90 / ext], 'albedo': 0.9, 'ior': 1.4}
        for backend, label in (('cpu', 'CPU'), ('gpu', 'GLSL on llvmpipe (CPU)')):
            rep = a.repeat if backend == 'cpu' else a.gpu_repeat
            frame(ln, v, t, sky_suns(1), backend, 1, media)  # warm-up: shaders, buffers, pages
            for k in KS:
                suns = sky_suns(k)
                f = frame(ln, v, t, suns, backend, rep, media)
                sep = sum(frame(ln, v, t, [s], backend, 1, media)['maps_ms'] for s in suns)
                rsm = f'{f["rsm_ms"]:.1f}' if backend == 'cpu' else 'in the sources job'
                lines.append(f'| {name} | {label} | {k} | {rsm} | {f["maps_ms"]:.1f} | {f["maps_ms"] / k:.2f} | '
                             f'{sep:.1f} | {f["total_ms"]:.0f} | {load()} |')
                print(lines[-1], flush=True)
    lines += ['', f'Load average at the end: {load()}.']
    with open(a.out, 'w') as fh:
        fh.write('\n'.join(lines) + '\n')
    print('wrote', a.out)


if __name__ == '__main__':
    main()
