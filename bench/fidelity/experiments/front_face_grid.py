"""The diffusion bake's front-lit exitance against the continuous solution it discretizes, as a
function of the diffusion length over the voxel (no Cycles needed). An 8 x 8 x 3 cm box lit straight
on by a sun, Subsurface Color 0.9 at Radius (20, 10, 5) mm (the fit slabs' material, whose three
channels differ only in scale), baked at 32-192 voxels; the face centre's radiance over E R / pi, R the
1D Green's function of the finite slab with the bake's coefficients (the walk-cap floor, the
index-matched boundary and the cosine-entry source depth: tests/python/test_diffusion.py's _slab).
Because the channels differ only in scale, the ratio is one function of l / h, l = 1 / sigma_tr.
    /usr/bin/python3 experiments/front_face_grid.py [path/to/build/native]"""
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'build', 'native'))
sys.path.insert(0, os.path.join(ROOT, 'addon'))
sys.path.insert(0, HERE)
import lucent_native as ln  # noqa: E402
from box_mesh import box  # noqa: E402
from thin_slab_grid import bake_coefficients, slab_green  # noqa: E402

T, W, E = 0.03, 0.08, 10.0


def main():
    m, sa, ssp, A = bake_coefficients()
    z0 = (2.0 / 3.0) / (sa + ssp)
    R = np.array([slab_green(T, sa[c], ssp[c], A)[0](z0[c]) for c in range(3)])
    ell = 1 / np.sqrt(3 * sa * (sa + ssp))
    v, f = box([-W / 2, -W / 2, -T / 2], [W / 2, W / 2, T / 2])
    sun = ln.Light(type='SUN', direction=[0, 0, -1], strength=E)
    med = ln.Medium(sigma_t=list(m['sigma_t']), albedo=list(m['albedo']), anisotropy=0.0, ior=1.4)
    print(f"l = {np.round(ell * 1e3, 2)} mm, mean free path {np.round(1e3 / (sa + ssp), 3)} mm")
    for res in (32, 48, 64, 96, 128, 192):
        p = ln.BakeParams(model='diffusion', resolution=res, threads=2)
        L = ln.bake(v, f, [sun], [med], p, points=np.array([[0, 0, T / 2]], np.float32))['radiance'][0]
        h = W / res
        cells = ', '.join(f"l/h {ell[c] / h:5.2f}: {L[c] / (E * R[c] / np.pi):.3f}" for c in range(3))
        print(f"{res:4d} voxels (h {h * 1e3:.2f} mm): {cells}")


if __name__ == '__main__':
    main()
