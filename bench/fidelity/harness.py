"""Python side of the fidelity harness (plain /usr/bin/python3, no bpy): make render jobs with
cache keys, run the missing ones in one headless Blender process, load the cached pixels."""

import functools
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CACHE = os.environ.get('LUCENT_FID_CACHE', os.path.join(HERE, 'cache'))
sys.path.insert(0, HERE)
import scenes  # noqa: E402

BLENDER = os.environ.get('BLENDER', 'blender')
BLENDER_ENV = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
BLENDER_ENV['EGL_PLATFORM'] = 'surfaceless'


@functools.lru_cache(None)
def blender_version():
    out = subprocess.run([BLENDER, '--version'], capture_output=True, text=True, env=BLENDER_ENV).stdout
    return out.split('\n')[0].replace('Blender', '').strip()


def job(scene, renderer, samples, bake=None):
    """One render: renderer 'cycles' | 'eevee' | 'lucent'; bake: lucent_native.bake keywords."""
    key_scene = dict(scene, _bake=bake) if bake is not None else scene
    key = scenes.scene_hash(key_scene, renderer, samples, blender_version())
    return {'scene': scene, 'renderer': renderer, 'samples': samples, 'bake': bake or {}, 'key': key}


def cached(j):
    return all(os.path.exists(os.path.join(CACHE, j['key'] + ext)) for ext in ('.npy', '.json'))


def run(jobs, log=None):
    """Render the jobs that are not cached yet, all in one Blender process."""
    todo = [j for j in jobs if not cached(j)]
    if not todo:
        return
    os.makedirs(CACHE, exist_ok=True)
    with tempfile.NamedTemporaryFile('w', suffix='.json', delete=False, dir=CACHE) as f:
        json.dump(todo, f)
        path = f.name
    cmd = [BLENDER, '-b', '--factory-startup', '-noaudio', '--python-exit-code', '1',
           '--python', os.path.join(HERE, 'blender_driver.py'), '--', path]
    try:
        p = subprocess.run(cmd, env=BLENDER_ENV, capture_output=True, text=True)
        if log:
            with open(log, 'a') as lf:
                lf.write(p.stdout[-20000:] + p.stderr[-20000:])
        if p.returncode != 0:
            raise RuntimeError(f"blender failed ({p.returncode}):\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}")
    finally:
        os.remove(path)


def load(j):
    """(pixels (H, W, 4) float32 linear RGBA, row 0 at the top; info dict)."""
    px = np.load(os.path.join(CACHE, j['key'] + '.npy'))
    with open(os.path.join(CACHE, j['key'] + '.json')) as f:
        return px, json.load(f)


if __name__ == '__main__':
    # Smoke: python3 harness.py SCENE_NAME RENDERER SAMPLES
    name, renderer, samples = sys.argv[1], sys.argv[2], int(sys.argv[3])
    sc = {s['name']: s for s in scenes.all_scenes('/work/shared/meshes') + scenes.fit_scenes()}[name]
    j = job(sc, renderer, samples, bake={'resolution': 64} if renderer == 'lucent' else None)
    run([j], log=os.path.join(CACHE, 'smoke.log'))
    px, info = load(j)
    print(info, px.shape, px[..., :3].mean(axis=(0, 1)), px[..., 3].mean())
