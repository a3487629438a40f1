"""Drift of a marked inclusion under bending (issue 5): how far the rest-pose material coordinates
(lucent_native.material_coords) let a vein or bone slide away from where the surface carries it.

A bar [0,L] x [-w,w] x [-w,w] (closed, subdivided along x) is bent into an arc of total angle theta
(an isometric bend of its centre line, the inside compressed and the outside stretched, as an
armature-skinned finger bends). A spherical inclusion of radius r sits at rest point p0 on the axis.
Each frame: voxelize the bent bar, map every medium voxel to its rest point, mark the voxels whose
rest point lies in the inclusion, and compare their centroid with the true bent position of p0.
Drift is reported in voxels of the bake grid.

    /usr/bin/python3 bench/media_drift.py [build_dir]     (default build/het)
"""
import glob
import os
import sys

import numpy as np


def bar_mesh(L=1.0, w=0.1, n=40):
    """Closed box bar with n segments along x: vertices (4(n+1),3) float32, triangles int32."""
    xs = np.linspace(0.0, L, n + 1)
    ring = np.array([[-w, -w], [w, -w], [w, w], [-w, w]])  # (y,z), counter-clockwise seen from +x
    V = np.array([[x, y, z] for x in xs for (y, z) in ring], np.float32)
    T = []
    for s in range(n):
        for e in range(4):
            a, b = 4 * s + e, 4 * s + (e + 1) % 4
            c, d = a + 4, b + 4
            T += [[a, b, d], [a, d, c]]
    T += [[0, 2, 1], [0, 3, 2]]                       # x = 0 cap, facing -x
    k = 4 * n
    T += [[k, k + 1, k + 2], [k, k + 2, k + 3]]        # x = L cap, facing +x
    return V, np.array(T, np.int32)


def bend(P, theta, L=1.0):
    """Bend points (N,3) of the bar around the y axis so its centre line becomes an arc of angle theta."""
    P = np.asarray(P, np.float64)
    if abs(theta) < 1e-9:
        return P.copy()
    R = L / theta
    phi = P[:, 0] / R
    r = R - P[:, 2]
    return np.stack([r * np.sin(phi), P[:, 1], R - r * np.cos(phi)], axis=1)


def measure_drift(ln, theta, resolution=48, p0=(0.5, 0.0, 0.0), radius=0.06):
    """Returns (drift in voxels, voxel size, marked voxel count)."""
    V, T = bar_mesh()
    Vd = bend(V, theta).astype(np.float32)
    g = ln.voxelize(Vd, T, resolution=resolution)
    mask = g.solid | g.surface
    mc = ln.material_coords(Vd, T, V, g.origin, g.voxel_size, mask)['coords']
    inc = mask & (np.linalg.norm(mc - np.asarray(p0), axis=-1) < radius)
    idx = np.argwhere(inc)
    centres = g.origin + (idx + 0.5) * g.voxel_size
    truth = bend(np.array([p0]), theta)[0]
    drift = np.linalg.norm(centres.mean(0) - truth) / g.voxel_size
    return drift, g.voxel_size, len(idx)


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else 'build/het'
    for d in (os.path.join(build, 'native'), build):
        if glob.glob(os.path.join(d, 'lucent_native*.so')):
            sys.path.insert(0, d)
    import lucent_native as ln
    print('| resolution | bend (deg) | inclusion at | drift (voxels) | marked voxels | voxel (mm) |')
    print('|---|---|---|---|---|---|')
    for res in (48, 96):
        for p0 in [(0.5, 0.0, 0.0), (0.5, 0.0, 0.06)]:
            for deg in [0, 30, 60, 90, 120, 180]:
                d, h, n = measure_drift(ln, np.radians(deg), resolution=res, p0=p0, radius=0.035 if p0[2] else 0.06)
                print(f'| {res} | {deg} | {p0} | {d:.2f} | {n} | {h * 1000:.1f} |', flush=True)


if __name__ == '__main__':
    main()
