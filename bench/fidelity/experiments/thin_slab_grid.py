"""The diffusion bake against the continuous solution it discretizes, on thin slabs lit from one
side: the lit face's exitance (reflection, R) and the far face's (transmission, T), each over the 1D
closed form of the same slab with the bake's coefficients (the walk-cap floor, the index-matched
boundary, the cosine-entry source depth), per channel, at several grids. No Cycles needed.

A W x W x T box (W = 4 cm), a sun straight on its top face, the fit slabs' material (Subsurface Color
0.9, Radius (20, 10, 5) mm: three diffusion lengths l). It shows how the error depends on where the
surface falls in its voxel: the grid is centred on the box, so T = n h puts both faces on voxel faces
and T = (n + 1/4) h does not. Where the faces are on voxel faces it also prints the bake's own
finite-volume scheme solved in 1D (finite_volume_1d), which the 3D bake of the slab should reproduce.
    /usr/bin/python3 experiments/thin_slab_grid.py [path/to/build/native]
    TS=0.0025,0.00265625 RES=64 ...   (thicknesses in metres, resolutions)"""
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'build', 'native'))
sys.path.insert(0, os.path.join(ROOT, 'addon'))
sys.path.insert(0, HERE)
import lucent_native as ln  # noqa: E402
import materials  # noqa: E402
from box_mesh import box  # noqa: E402

E, W = 10.0, 0.04
FDR_INDEX_MATCHED = -1.440 + 0.710 + 0.668 + 0.0636  # F_dr at eta 1: the bake's index-matched boundary
INDEX_MATCHED_A = (1 + FDR_INDEX_MATCHED) / (1 - FDR_INDEX_MATCHED)  # Robin A = (1 + F_dr) / (1 - F_dr)


def slab_green(thickness, sa, ssp, A):
    """(R(z), T(z)): exitance at the lit face (z = 0) and at the far face per unit source at depth z
    of a slab with Robin boundaries, phi = 2 A D dphi/dn on both faces (the Green's function
    u1(z<) u2(z>) / (D w), w the Wronskian)."""
    D = 1 / (3 * (sa + ssp))
    k, zb = np.sqrt(sa / D), 2 * A * D
    u1 = lambda z: np.sinh(k * z) + k * zb * np.cosh(k * z)  # noqa: E731
    u2 = lambda z: np.sinh(k * (thickness - z)) + k * zb * np.cosh(k * (thickness - z))  # noqa: E731
    w = k * u2(0) + u1(0) * (k * np.cosh(k * thickness) + k * k * zb * np.sinh(k * thickness))
    return (lambda z: u1(0) * u2(z) / (D * w) / (2 * A)), (lambda z: u1(z) * u2(thickness) / (D * w) / (2 * A))


def finite_volume_1d(n, h, sa, ssp, A):
    """(R, T) of the bake's own scheme in 1D: n cells of size h, the Robin face conductance
    2 D / (h + 4 A D), all the power into the first cell (where the bake's sources land when the
    surface is on a voxel face). Per unit source."""
    D = 1 / (3 * (sa + ssp))
    G = 2 * D / (h + 4 * A * D)
    M = np.diag(np.full(n, sa * h + 2 * D / h)) - np.diag(np.full(n - 1, D / h), 1) - np.diag(np.full(n - 1, D / h), -1)
    M[0, 0] += G - D / h
    M[-1, -1] += G - D / h
    if n == 1:
        M[0, 0] = sa * h + 2 * G
    phi = np.linalg.solve(M, np.eye(n)[0])
    return G * phi[0], G * phi[-1]


def bake_coefficients():
    m, _ = materials.medium_from_subsurface((0.9,) * 3, (0.02, 0.01, 0.005), 0.0, 1.4, materials.RW_SKIN, (3, 4))
    b = ln.calibrated_params()['absorption_floor']
    st, al = np.array(m['sigma_t']), np.array(m['albedo'])
    return m, st * (1 - al + b), st * al, INDEX_MATCHED_A


def main():
    m, sa, ssp, A = bake_coefficients()
    z0 = (2.0 / 3.0) / (sa + ssp)
    ell = 1 / np.sqrt(3 * sa * (sa + ssp))
    med = ln.Medium(sigma_t=list(m['sigma_t']), albedo=list(m['albedo']), anisotropy=0.0, ior=1.4)
    sun = ln.Light(type='SUN', direction=[0, 0, -1], strength=E)
    print(f"l = {np.round(ell * 1e3, 2)} mm; columns R and T: bake / continuous per channel")
    for T in [float(x) for x in os.environ.get('TS', '0.002,0.0025,0.004,0.008').split(',')]:
        greens = [slab_green(T, sa[c], ssp[c], A) for c in range(3)]
        v, f = box([-W / 2, -W / 2, -T / 2], [W / 2, W / 2, T / 2])
        for res in [int(x) for x in os.environ.get('RES', '32,64,128').split(',')]:
            p = ln.BakeParams(model='diffusion', resolution=res, threads=2)
            pts = np.array([[0, 0, T / 2], [0, 0, -T / 2]], np.float32)
            out = ln.bake(v, f, [sun], [med], p, points=pts)['radiance']
            h = W / res
            r = ' '.join(f"{out[0][c] / (E * greens[c][0](z0[c]) / np.pi):.2f}" for c in range(3))
            t = ' '.join(f"{out[1][c] / (E * greens[c][1](z0[c]) / np.pi):.2f}" for c in range(3))
            line = (f"T {T * 1e3:6.3f} mm = {T / h:5.2f} h, res {res:4d}, l/h "
                    f"{' '.join(f'{e / h:5.2f}' for e in ell)} | R {r} | T {t}")
            n = int(round(T / h))
            if abs(T / h - n) < 1e-6:  # faces on voxel faces: the 1D scheme alone, for comparison
                fv = [finite_volume_1d(n, h, sa[c], ssp[c], A) for c in range(3)]
                line += (" | 1D scheme R " + ' '.join(f"{fv[c][0] / greens[c][0](z0[c]):.2f}" for c in range(3)) +
                         " T " + ' '.join(f"{fv[c][1] / greens[c][1](z0[c]):.2f}" for c in range(3)))
            print(line)


if __name__ == '__main__':
    main()
