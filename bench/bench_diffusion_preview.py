"""Time per live-preview frame of the diffusion model through ln.bake (issue 11): a mesh at 64 voxels,
three distinct channels (the harness's bunny material), the sun turning 2 degrees per frame, one
thread. Each frame is timed as thread CPU time (time.thread_time: the engine computes on the
calling thread with threads=1, so the other users of this shared machine barely change it) and wall
time, three ways:
  cold   a one-off bake per frame (no state: operator, hierarchy and the solve from zero)
  warm   the live preview's way, one ln.DiffusionState kept for the object (solver reuse, warm start)
  calibrated, for comparison (the shortest-path model's frame).
Usage: LUCENT_BUILD=build /usr/bin/python3 bench/bench_diffusion_preview.py [mesh.ply] [resolution] [frames]"""
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.environ.get('LUCENT_BUILD', os.path.join(ROOT, 'build')), 'native'))
sys.path.insert(0, os.path.join(ROOT, 'addon'))
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import engine_calls  # noqa: E402
import lucent_native as ln  # noqa: E402
import materials  # noqa: E402


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, '..', 'shared', 'meshes', 'bunny.ply')
    res = int(sys.argv[2]) if len(sys.argv) > 2 else 64
    frames = int(sys.argv[3]) if len(sys.argv) > 3 else 8
    v, f = engine_calls.read_ply(path)
    v = v.astype(np.float64)
    lo, hi = v.min(0), v.max(0)
    v = ((v - 0.5 * (lo + hi)) * (0.05 / (hi[1] - lo[1]))).astype(np.float32)  # 5 cm tall, as the harness
    f = f.astype(np.int32)
    m, _ = materials.medium_from_subsurface((0.9, 0.8, 0.7), (0.012, 0.006, 0.003), 0.0, 1.4, materials.RW_SKIN,
                                            (3, 4))
    media = [ln.Medium(**m)]

    def sun(i):
        a = math.radians(2.0 * i)
        return [ln.Light(type='SUN', direction=[math.sin(a), -0.35, math.cos(a)], strength=10.0)]

    def run(model, state):
        p = ln.BakeParams(model=model, resolution=res, threads=1)
        cpu, wall, stages = [], [], []
        for i in range(frames):
            t0, w0 = time.thread_time(), time.perf_counter()
            r = ln.bake(v, f, sun(i), media, p, diffusion_state=state)
            cpu.append((time.thread_time() - t0) * 1e3)
            wall.append((time.perf_counter() - w0) * 1e3)
            stages.append(dict(r['times']))
        return cpu, wall, stages

    print(f"{os.path.basename(path)} at {res} voxels, 3 channels, threads 1, {frames} frames "
          f"(load average {os.getloadavg()[0]:.1f}):")
    state = ln.DiffusionState()
    for label, model, st in (('diffusion cold', 'diffusion', None), ('diffusion warm', 'diffusion', state),
                             ('calibrated', 'calibrated', None)):
        cpu, wall, stages = run(model, st)
        later = slice(1, None)  # the first frame of each run also pays for fresh pages and the hierarchy
        s = {k: np.median([x[k] for x in stages[later]]) for k in stages[0]}
        print(f"  {label:15s} frame 1: {cpu[0]:6.1f} ms cpu; frames 2-{frames}: median {np.median(cpu[later]):6.1f} "
              f"ms cpu (best {min(cpu[later]):.1f}), wall {np.median(wall[later]):6.1f} ms; stages (wall, median): "
              + ', '.join(f"{k[:-3]} {x:.1f}" for k, x in s.items() ))
        if st is not None:
            print(f"  {'':15s} state: {st.frames} frames, last warm {st.warm}, {st.iterations} iterations, "
                  f"residual {st.residual:.1e}")


if __name__ == '__main__':
    main()
