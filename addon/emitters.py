"""Emissive meshes as lights (issue 14): triangles with an emitted radiance -> engine AREA lights.

Pure Python and numpy (no bpy). An Emission shader of strength S and colour C emits the radiance
L = S C from every point of its surface, into the hemisphere of its normal, falling off as the cosine
(a Lambertian emitter: Cycles' emission, which a background of the same colour matches). A patch of
area A then has the radiant intensity I(theta) = L A cos(theta) along theta from its normal, which
is the engine's AREA light with strength = L A (units.py: "radiant intensity along the normal").

The mesh is split into `count` patches of about equal emitted power (radiance luminance times area),
by a deterministic sort of the triangles along the longest axis of their power-weighted spread,
cut recursively where the power halves (the median cut of environment.py, on triangles). Each patch
becomes one AREA light at its power centroid, facing its area-weighted mean normal, a square of the
patch's area, carrying the patch's whole power: the total intensity sum L A, and so the irradiance
far from the mesh, is kept exactly; close to it a patch is a single square light, the approximation
that more patches refine.
"""

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


class EmitterError(ValueError):
    """Emissive geometry that cannot become lights (bad shapes, NaN, negative radiance)."""


def triangle_frames(vertices, triangles):
    """(areas (T,), unit normals (T,3), centroids (T,3)) of world-space triangles (metres)."""
    V = np.asarray(vertices, np.float64)
    F = np.asarray(triangles, np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise EmitterError("vertices must be (V,3) and triangles (T,3)")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise EmitterError("a triangle index is outside the vertices")
    if not np.isfinite(V).all():
        raise EmitterError("an emissive mesh has NaN or infinite vertices")
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cross = np.cross(b - a, c - a)
    twice = np.linalg.norm(cross, axis=1)
    normals = np.divide(cross, twice[:, None], out=np.zeros_like(cross), where=twice[:, None] > 0)
    return 0.5 * twice, normals, (a + b + c) / 3.0


def _subdivide(vertices, triangles, radiance, count):
    """Midpoint-splits every triangle into four until there are at least `count` triangles (at most
    four rounds), so that a one-quad lamp (two triangles) still becomes `count` patches: otherwise
    its light would come from two squares at the triangles' centroids, too far from the edges that
    lie closest to the lit object. radiance (T,3) follows its triangles. Area and power are kept."""
    V, F, L = vertices, triangles, radiance
    for _ in range(4):
        if len(F) >= count:
            break
        a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        n = len(V)
        m = len(F)
        ab, bc, ca = np.arange(m) + n, np.arange(m) + n + m, np.arange(m) + n + 2 * m
        V = np.concatenate([V, 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a)])
        F = np.concatenate([np.stack(t, 1) for t in ((F[:, 0], ab, ca), (ab, F[:, 1], bc), (ca, bc, F[:, 2]),
                                                     (ab, bc, ca))])
        L = np.concatenate([L] * 4)
    return V, F, L


def _cut(order, weights, positions, count):
    """Splits the index list `order` into `count` groups of about equal weight (median cut)."""
    groups = [order]
    while len(groups) < count:
        sizes = [weights[g].sum() if len(g) > 1 else -1.0 for g in groups]
        i = int(np.argmax(sizes))
        if sizes[i] <= 0.0:
            break
        g = groups[i]
        spread = positions[g].max(0) - positions[g].min(0)
        axis = int(np.argmax(spread))
        g = g[np.argsort(positions[g, axis], kind='stable')]
        cum = np.cumsum(weights[g])
        k = int(np.searchsorted(cum, 0.5 * cum[-1])) + 1
        k = min(max(k, 1), len(g) - 1)
        groups[i:i + 1] = [g[:k], g[k:]]
    return groups


def mesh_lights(vertices, triangles, radiance, count, name='Emitter'):
    """Engine AREA light dicts for an emissive mesh.

    vertices: (V,3) world metres; triangles: (T,3) indices; radiance: (3,) for the whole mesh or
    (T,3) per triangle, linear, >= 0 (Emission strength times colour). Faces with zero radiance or area
    emit nothing; [] when nothing emits."""
    areas, normals, centres = triangle_frames(vertices, triangles)
    L = np.asarray(radiance, np.float64)
    if L.shape == (3,):
        L = np.broadcast_to(L, (len(areas), 3))
    if L.shape != (len(areas), 3):
        raise EmitterError(f"radiance must be (3,) or (T,3) with T = {len(areas)}, not {L.shape}")
    if not np.isfinite(L).all() or (L < 0).any():
        raise EmitterError("emitted radiance must be finite and >= 0")
    if count < 1:
        raise EmitterError("the number of lights per emissive mesh must be >= 1")
    if len(areas) < count:
        V, F, L = _subdivide(np.asarray(vertices, np.float64), np.asarray(triangles, np.int64), L, count)
        areas, normals, centres = triangle_frames(V, F)
    power = L * areas[:, None]  # intensity along the normal, W/sr per channel
    weights = power @ LUMINANCE
    live = np.flatnonzero(weights > 0.0)
    if live.size == 0:
        return []
    lights = []
    for k, g in enumerate(_cut(live, weights, centres, count)):
        w = weights[g]
        p = power[g].sum(0)
        area = areas[g].sum()
        centre = (centres[g] * w[:, None]).sum(0) / w.sum()
        n = (normals[g] * areas[g, None]).sum(0)
        length = np.linalg.norm(n)
        # A closed patch (a whole sphere) has no mean facing: take its brightest triangle's.
        n = n / length if length > 1e-9 * area else normals[g[int(np.argmax(w))]]
        # A square of the patch's area in the plane of its normal (units.py: half-extents area_u, area_v).
        t = np.cross(n, (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0))
        t /= np.linalg.norm(t)
        s = np.cross(n, t)
        half = 0.5 * np.sqrt(area)
        strength = float(p.max())
        lights.append({'type': 'AREA', 'position': tuple(float(x) for x in centre),
                       'direction': tuple(float(x) for x in n), 'color': tuple(float(x) for x in p / strength),
                       'strength': strength, 'area_u': tuple(float(x) for x in t * half),
                       'area_v': tuple(float(x) for x in s * half), 'area_samples': 2, 'name': f"{name} {k}"})
    return lights
