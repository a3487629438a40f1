"""Lucent renders for the fidelity comparison and the speed/accuracy sweep (one Blender process).

Per comparison scene: the presets (DRAFT / PREVIEW / FINAL of addon/properties.py) with both edge-cost
models, and the auto resolution with the calibrated model. On the sweep scenes: one setting at a time
around PREVIEW (resolution 32..256, connectivity 6/18/26, RSM factor 1/2/4, channels 1/3, cutoff from
display precision, model paper/calibrated, backend cpu/gpu)."""
import math
import os
import sys

import harness
import refs

sys.path.insert(0, os.path.join(harness.ROOT, 'build', 'fid'))
sys.path.insert(0, os.path.join(harness.ROOT, 'addon'))
import lucent_native as ln  # noqa: E402
import materials  # noqa: E402

PRESETS = {  # addon/properties.py
    'DRAFT': {'resolution': 32, 'rsm_factor': 1, 'connectivity': 6},
    'PREVIEW': {'resolution': 64, 'rsm_factor': 2, 'connectivity': 18},
    'FINAL': {'resolution': 128, 'rsm_factor': 3, 'connectivity': 26},
}
SWEEP_SCENES = ('slab_t6mm_a0.9', 'sphere_side', 'bunny')
LUCENT_SAMPLES = 4  # emission seen through the camera: the samples only anti-alias


def media_of(scene):
    return [materials.medium_from_subsurface(m['color'], m['radius'], m['anisotropy'], m['ior'], materials.RW_SKIN,
                                             (3, 4))[0] for m in scene['materials']]


def extent_of(scene):
    g = scene['geometry']
    if g['type'] == 'box':
        return max(g['size'])
    if g['type'] == 'uv_sphere':
        return 2 * g['radius']
    if g['type'] == 'shell':
        return 2 * g['radius'] * math.sin(math.radians(g['cap_angle']))
    return g['height'] * 1.6  # PLYs: scaled by height; the longest axis is a little longer


def chord_of(scene):
    """Mean chord 4V/A of the scene's mesh (from timing.py's dump of the bake inputs), 0 if not dumped yet."""
    j = harness.job(scene, 'dump', 0)
    p = os.path.join(harness.CACHE, j['key'] + '.npz')
    if not os.path.exists(p):
        return 0.0
    import numpy as np
    d = np.load(p)
    return ln.mean_chord_length(d['vertices'], d['triangles'])


def auto_res(scene, voxels_per_length=2.0):
    return ln.auto_resolution(extent_of(scene), media_of(scene), chord_of(scene), voxels_per_length, 6.0, 16, 256)


def cutoff_for(scene, bits, model):
    media = media_of(scene)
    n = max(max(ln.calibrated_normalization(m)) for m in media) if model == 'calibrated' else 1.0
    return ln.display_cutoff(scene['light']['strength'], media[0]['ior'], bits, n)


def variants(scene):
    """[(label, group, bake kwargs)]"""
    out = []
    for model in ('paper', 'calibrated'):
        for name, p in PRESETS.items():
            out.append((f"{name.lower()}/{model}", 'preset', dict(p, model=model)))
    out.append(("auto/calibrated", 'preset', dict(PRESETS['PREVIEW'], resolution=auto_res(scene), model='calibrated')))
    out.append(("auto4/calibrated", 'preset',
                dict(PRESETS['PREVIEW'], resolution=auto_res(scene, 4.0), model='calibrated')))
    if scene['name'] in SWEEP_SCENES:
        base = dict(PRESETS['PREVIEW'], model='calibrated')
        for r in (32, 48, 96, 128, 192, 256):
            out.append((f"res{r}", 'resolution', dict(base, resolution=r)))
        for r in (32, 128, 256):
            out.append((f"res{r}/paper", 'resolution', dict(base, resolution=r, model='paper')))
        for c in (6, 26):
            out.append((f"conn{c}", 'connectivity', dict(base, connectivity=c)))
        for f in (1, 4):
            out.append((f"rsm{f}", 'rsm_factor', dict(base, rsm_factor=f)))
        out.append(("channels1", 'channels', dict(base, channels=1)))
        out.append(("gpu/paper", 'backend', dict(base, model='paper', backend='gpu')))
        for bits in (8, 16):
            out.append((f"cutoff{bits}bit", 'cutoff', dict(base, cutoff=cutoff_for(scene, bits, 'calibrated'))))
    return out


def jobs():
    js = []
    for s in refs.comparison_scenes():
        for label, group, kw in variants(s):
            j = harness.job(s, 'lucent', LUCENT_SAMPLES, bake=kw)
            j['label'], j['group'] = label, group
            js.append(j)
    return js


def gpu_available():
    try:
        ln.gpu_info()
        return True
    except Exception as e:  # noqa: BLE001 - any failure means no GPU backend here
        return str(e)


if __name__ == '__main__':
    harness.run(jobs(), log=os.path.join(harness.CACHE, 'sweep.log'))
    print('gpu:', gpu_available())
