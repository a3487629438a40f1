"""Front-lit thick slabs against Cycles: is the diffusion bake's front-lit deficit (sphere_side at
0.85 of Cycles' level) the model's on a flat face, or the curved subject's? A 8 x 8 x 3 cm box lit
from the camera's side by a sun along -z (straight on, and at 60 degrees), Subsurface Color 0.5 /
0.7 / 0.9 at the fit slabs' Radius (20, 10, 5) mm and sphere_side's material; the reflected radiance at
the face's centre over Cycles' mean of the central 2 cm (256 spp, 16 x 16 px), per channel.
    /usr/bin/python3 experiments/front_slab.py [path/to/build/native]"""
import copy
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'build', 'native'))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, 'addon'))
sys.path.insert(0, HERE)
import harness  # noqa: E402
import lucent_native as ln  # noqa: E402
import materials  # noqa: E402
import scenes  # noqa: E402
from box_mesh import box  # noqa: E402

T = 0.03
CASES = [('A0.5', (0.5,) * 3, scenes.SLAB_RADIUS), ('A0.7', (0.7,) * 3, scenes.SLAB_RADIUS),
         ('A0.9', (0.9,) * 3, scenes.SLAB_RADIUS), ('sphere_mat', (0.9, 0.8, 0.7), (0.012, 0.006, 0.003))]
ANGLES = (0.0, 60.0)


def scene(name, color, radius, angle):
    s = copy.deepcopy(scenes.slab(T, 0.9, fit=True))
    s['name'] = f'front_{name}_{angle:g}'
    s['materials'] = [scenes.material(color, radius=radius)]
    a = np.radians(angle)
    s['light'] = {'type': 'SUN', 'strength': 10.0, 'direction': (float(np.sin(a)), 0.0, float(-np.cos(a)))}
    s['backlit'] = False
    return s



def main():
    jobs = {(n, a): harness.job(scene(n, c, r, a), 'cycles', 256) for n, c, r in CASES for a in ANGLES}
    harness.run(list(jobs.values()))
    v, f = box([-0.04, -0.04, -T / 2], [0.04, 0.04, T / 2])
    for n, c, r in CASES:
        m, _ = materials.medium_from_subsurface(c, r, 0.0, 1.4, materials.RW_SKIN, (3, 4))
        med = ln.Medium(sigma_t=list(m['sigma_t']), albedo=list(m['albedo']), anisotropy=m['anisotropy'], ior=m['ior'])
        cells = []
        for a in ANGLES:
            px, _ = harness.load(jobs[(n, a)])
            mean = px[..., :3].reshape(-1, 3).astype(np.float64).mean(0)
            s = jobs[(n, a)]['scene']['light']
            sun = ln.Light(type='SUN', direction=list(s['direction']), strength=s['strength'])
            row = []
            for res in (64, 128):
                p = ln.BakeParams(model='diffusion', resolution=res, threads=2)
                L = ln.bake(v, f, [sun], [med], p, points=np.array([[0, 0, T / 2]], np.float32))['radiance'][0]
                row.append(' '.join(f'{L[k] / mean[k]:.2f}' for k in range(3)))
            cells.append(f"{a:g} deg: 64 {row[0]} | 128 {row[1]}")
        print(f"{n}: " + ' || '.join(cells))


if __name__ == '__main__':
    main()
