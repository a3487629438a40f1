"""Lucent's diffusion bake against the Cycles fit slabs (fit_render.py: Subsurface Color 0.5 / 0.7 /
0.9, 2-16 mm, Radius (20, 10, 5) mm, IOR 1.4, a sun from behind): the exit radiance at the exit
face's centre over Cycles' mean of the central 2 cm, per colour, thickness and channel ('-' where
Cycles' own standard error is over 30 %). Compares builds, e.g. before and after a model change:
    LUCENT_FID_CACHE=... /usr/bin/python3 experiments/fit_slab_exit.py path/to/build/native
Used for docs/fidelity_hetero.md ("Rerun on diffusion-v5")."""
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'build', 'native'))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, 'addon'))
sys.path.insert(0, HERE)
import fit_slabs  # noqa: E402
import lucent_native as ln  # noqa: E402
from fit_render import slab_table  # noqa: E402
from box_mesh import box  # noqa: E402



def main():
    rows = {}
    for A, T, mean, se, _ in slab_table():
        m = fit_slabs.medium_of(A)
        med = ln.Medium(sigma_t=list(m['sigma_t']), albedo=list(m['albedo']), anisotropy=m['anisotropy'],
                        ior=m['ior'])
        v, f = box([-0.04, -0.04, -T / 2], [0.04, 0.04, T / 2])
        sun = ln.Light(type='SUN', direction=[0, 0, 1], strength=fit_slabs.E)
        p = ln.BakeParams(model='diffusion', resolution=64, threads=2)
        L = ln.bake(v, f, [sun], [med], p, points=np.array([[0, 0, T / 2]], np.float32))['radiance'][0]
        rel = se / np.maximum(mean, 1e-30)
        rows.setdefault(A, []).append((T, [L[c] / mean[c] if mean[c] > 0 and rel[c] < 0.3 else np.nan
                                           for c in range(3)]))
    for A, r in rows.items():
        cells = [f"{T * 1000:.0f} mm " + ' '.join('-' if np.isnan(x) else f'{x:.2f}' for x in q) for T, q in r]
        print(f"Color {A}: " + ' | '.join(cells))


if __name__ == '__main__':
    main()
