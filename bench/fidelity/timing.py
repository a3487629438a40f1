"""Lucent's time per frame, measured apart from the renders: every sweep job's bake re-run in
plain Python (no Blender, no Cycles in the same process), best of REPEAT, threads = FID_THREADS (default 1,
see THREADS). Also the "model only what the scene needs" savings. Writes cache/timing.json
and cache/savings.json."""
import importlib.util
import json
import os
import sys
import time
import types

import numpy as np

import harness
import refs
import sweep

sys.path.insert(0, os.path.join(harness.ROOT, 'bench'))
from engine_calls import bake_kw  # noqa: E402

ln = sweep.ln
REPEAT = int(os.environ.get('FID_REPEAT', 3))
# One thread: on this shared 2-core machine (load ~10) two OpenMP threads stall at every barrier
# when one is descheduled, which made timings vary 10x; one thread is the stable (upper) bound.
THREADS = int(os.environ.get('FID_THREADS', 1))


def dump_jobs():
    return [harness.job(s, 'dump', 0) for s in refs.comparison_scenes()]


def inputs(scene):
    j = harness.job(scene, 'dump', 0)
    d = np.load(os.path.join(harness.CACHE, j['key'] + '.npz'))
    info = harness.load(j)[1]
    return d['vertices'], d['triangles'], d['triangle_media'], info['media'], info['light']


def bake(scene, kw, repeat=REPEAT, **extra):
    v, t, tm, media, light = inputs(scene)
    best = None
    for _ in range(repeat):
        r = bake_kw(ln, v, t, [light], media=media, triangle_media=tm if len(media) > 1 else None,
                               threads=THREADS, **dict(kw, **extra))
        if best is None or r['times']['total_ms'] < best['times']['total_ms']:
            best = r
    return best


def gather_module():
    """addon/gather.py with a stub bpy: input_hash is numpy, json and the engine's digest."""
    sys.modules.setdefault('bpy', types.ModuleType('bpy'))
    pkg = types.ModuleType('lucent_addon')
    pkg.__path__ = [os.path.join(harness.ROOT, 'addon')]
    sys.modules['lucent_addon'] = pkg
    sys.modules['lucent_addon.lucent_native'] = ln  # bridge.digest (input_hash) finds the engine loaded here
    path = os.path.join(harness.ROOT, 'addon', 'gather.py')
    spec = importlib.util.spec_from_file_location('lucent_addon.gather', path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules['lucent_addon.gather'] = mod
    spec.loader.exec_module(mod)
    return mod


def savings():
    scs = {s['name']: s for s in refs.comparison_scenes()}
    out = {}
    prev = dict(sweep.PRESETS['PREVIEW'], model='calibrated')
    # 1. Solve once where the channels are equal: a grey medium vs the same medium with one
    #    channel's sigma 1e-6 larger (which forces three solves; the image is the same).
    s = scs['bunny']
    v, t, tm, media, light = inputs(s)
    grey = dict(media[0], sigma_t=(600.0, 600.0, 600.0), albedo=(0.99, 0.99, 0.99))
    almost = dict(grey, sigma_t=(600.0, 600.0, 600.0 * (1 + 1e-6)))
    def fastest(media):
        runs = (bake_kw(ln, v, t, [light], media=media, threads=THREADS, **prev) for _ in range(REPEAT))
        return min(runs, key=lambda r: r['times']['total_ms'])

    rg, ra = fastest(grey), fastest(almost)
    out['grey'] = {'one_solve_ms': rg['times']['total_ms'], 'three_solves_ms': ra['times']['total_ms'],
                   'one_solve_solve_ms': rg['times']['solve_ms'], 'three_solves_solve_ms': ra['times']['solve_ms'],
                   'max_abs_diff': float(np.abs(np.asarray(rg['radiance']) - np.asarray(ra['radiance'])).max())}
    # 2. Cutoff from display precision, on every sweep scene.
    out['cutoff'] = {}
    for n in sweep.SWEEP_SCENES:
        full = bake(scs[n], prev)
        for bits in (8, 16):
            c = sweep.cutoff_for(scs[n], bits, 'calibrated')
            cut = bake(scs[n], prev, cutoff=c)
            a, b = np.asarray(full['radiance']), np.asarray(cut['radiance'])
            out['cutoff'][f"{n}/{bits}"] = {
                'cutoff': c, 'full_ms': full['times']['total_ms'], 'cut_ms': cut['times']['total_ms'],
                'full_solve_ms': full['times']['solve_ms'], 'cut_solve_ms': cut['times']['solve_ms'],
                'max_abs_diff_over_max': float(np.abs(a - b).max() / max(a.max(), 1e-30))}
    # 3. Auto resolution vs FINAL's fixed 128, per scene (time here; error in report.json).
    out['auto'] = {}
    for n, sc in scs.items():
        ra = sweep.auto_res(sc)
        out['auto'][n] = {'auto_res': ra, 'auto_ms': bake(sc, dict(prev, resolution=ra))['times']['total_ms'],
                          'res128_ms': bake(sc, dict(prev, resolution=128))['times']['total_ms']}
    # 4. Skip unchanged objects/frames: the add-on's input hash against a bake.
    g = gather_module()
    s = scs['dragon']
    v, t, tm, media, light = inputs(s)
    job = g.contract.BakeJob(object='dragon', mesh='dragon', vertices=v, triangles=t, lights=[light], media=media,
                             num_points=len(v))
    settings = g.contract.DEFAULTS.replace(**prev)
    t0 = time.perf_counter()
    for _ in range(20):
        g.input_hash(job, settings)
    hash_ms = (time.perf_counter() - t0) / 20 * 1000
    out['skip'] = {'scene': 'dragon', 'hash_ms': hash_ms, 'bake_ms': bake(s, prev)['times']['total_ms']}
    return out


def main():
    harness.run(dump_jobs(), log=os.path.join(harness.CACHE, 'dump.log'))
    scs = {s['name']: s for s in refs.comparison_scenes()}
    res = {}
    for j in sweep.jobs():
        kw = dict(j['bake'])
        try:
            r = bake(scs[j['scene']['name']], kw)
            res[j['key']] = dict(r['times'], label=j['label'], scene=j['scene']['name'])
        except Exception as e:  # noqa: BLE001 - record what failed (e.g. no GPU)
            res[j['key']] = {'error': str(e), 'label': j['label'], 'scene': j['scene']['name']}
        print(j['scene']['name'], j['label'], res[j['key']].get('total_ms', res[j['key']].get('error')), flush=True)
    with open(os.path.join(harness.CACHE, 'timing.json'), 'w') as f:
        json.dump(res, f, indent=1)
    sv = savings()
    with open(os.path.join(harness.CACHE, 'savings.json'), 'w') as f:
        json.dump(sv, f, indent=1)
    print(json.dumps(sv, indent=1))


if __name__ == '__main__':
    main()
