"""World lighting as K sun lights (issue 14): an equirectangular radiance map -> engine light dicts.

Pure Python and numpy (no bpy): world.py captures the world as an equirectangular image; this module
turns it into lights the engine already renders, each a sun with its own reflective shadow map.

Convention (Blender's, checked by rendering an Environment Texture through a narrow camera): the
pixel at (u, v), v counted from the bottom row as Blender stores images, holds the radiance arriving
from the world direction
    x = cos(lat) cos(lon), y = cos(lat) sin(lon), z = sin(lat),
    lon = 2 pi (0.5 - u), lat = pi (v - 0.5),
so the image centre faces +X and +Y sits at u = 0.25.

Sampling: median cut (Debevec, "A Median Cut Algorithm for Light Probe Sampling", SIGGRAPH 2005
posters): the map is split recursively, always across the longer side of a region (its width
measured at the region's mid latitude) at the point that halves its luminance times solid angle,
until there are K regions. Each region becomes one sun placed at its energy centroid and carrying
the region's whole irradiance at normal incidence, E_k = sum L dw (per channel). The total,
sum_k E_k = integral of L over the sphere, is therefore preserved exactly, and the split is
deterministic, so the live preview does not flicker from frame to frame. A sun of strength E lights
a surface facing it with irradiance E (units.py), the units in which a Background of colour L gives
radiance L.
"""

import math

import numpy as np

# Rec. 709 luminance: the weight that decides where to cut (the colour is carried in full).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


class EnvironmentMapError(ValueError):
    """An environment map that cannot be sampled (wrong shape, NaN, negative radiance)."""


def pixel_directions(height, width):
    """(H, W, 3) unit world directions of the pixel centres, row 0 at the bottom (Blender's order)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    lon = 2.0 * math.pi * (0.5 - u)[None, :]
    lat = math.pi * (v - 0.5)[:, None]
    return np.stack(np.broadcast_arrays(np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)), -1)


def pixel_solid_angles(height, width):
    """(H, 1) solid angle of each pixel of a row, steradians (the rows sum to 4 pi over the image)."""
    edges = math.pi * (np.arange(height + 1) / height - 0.5)
    return ((np.sin(edges[1:]) - np.sin(edges[:-1])) * (2.0 * math.pi / width))[:, None]


def direction_to_uv(d):
    """The (u, v) of a world direction (the inverse of pixel_directions' mapping)."""
    d = np.asarray(d, np.float64)
    d = d / np.linalg.norm(d)
    return (0.5 - math.atan2(d[1], d[0]) / (2.0 * math.pi)) % 1.0, 0.5 + math.asin(np.clip(d[2], -1, 1)) / math.pi


def check_map(image):
    """(H, W, 3) float64 radiance from an (H, W, 3|4) array; raises EnvironmentMapError."""
    a = np.asarray(image, np.float64)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise EnvironmentMapError(f"an environment map must have shape (H, W, 3) or (H, W, 4), not {a.shape}")
    a = a[..., :3]
    if not np.isfinite(a).all():
        raise EnvironmentMapError("the environment map holds NaN or infinite radiance")
    if (a < 0).any():
        raise EnvironmentMapError("the environment map holds negative radiance")
    return a


def _split(region, energy, weights):
    """Cuts region (r0, r1, c0, c1) across its longer side where its luminance energy halves."""
    r0, r1, c0, c1 = region
    mid_lat = math.pi * (0.5 * (r0 + r1) / energy.shape[0] - 0.5)
    width = (c1 - c0) * math.cos(mid_lat) * 2.0 / energy.shape[1]
    height = (r1 - r0) / energy.shape[0]
    along_rows = height >= width
    if along_rows and r1 - r0 < 2:
        along_rows = False
    if not along_rows and c1 - c0 < 2:
        along_rows = True
    profile = weights[r0:r1, c0:c1].sum(axis=1 if along_rows else 0)
    cum = np.cumsum(profile)
    k = int(np.searchsorted(cum, 0.5 * cum[-1])) + 1 if cum[-1] > 0 else len(profile) // 2
    k = min(max(k, 1), len(profile) - 1)
    if along_rows:
        return (r0, r0 + k, c0, c1), (r0 + k, r1, c0, c1)
    return (r0, r1, c0, c0 + k), (r0, r1, c0 + k, c1)


def median_cut(image, count):
    """count suns for an (H, W, 3) radiance map: list of (direction towards the light (3,), irradiance
    at normal incidence per channel (3,)), brightest first. count is rounded down to what the map's
    pixels allow; a black map gives []."""
    L = check_map(image)
    H, W, _ = L.shape
    if count < 1:
        raise EnvironmentMapError("the number of environment lights must be >= 1")
    energy = L * pixel_solid_angles(H, W)[..., None]  # radiance * solid angle: irradiance at normal incidence
    weights = energy @ LUMINANCE
    if not weights.sum() > 0.0:
        return []
    dirs = pixel_directions(H, W)
    regions = [(0, H, 0, W)]
    while len(regions) < min(count, H * W):
        # Split the region with the most energy that can still be split (ties: the first).
        order = sorted(range(len(regions)), key=lambda i: -weights[regions[i][0]:regions[i][1],
                                                                   regions[i][2]:regions[i][3]].sum())
        i = next((i for i in order if (regions[i][1] - regions[i][0]) * (regions[i][3] - regions[i][2]) > 1), None)
        if i is None:
            break
        regions[i:i + 1] = list(_split(regions[i], energy, weights))
    lights = []
    for r0, r1, c0, c1 in regions:
        w = weights[r0:r1, c0:c1]
        e = energy[r0:r1, c0:c1].reshape(-1, 3).sum(0)
        if not e.max() > 0.0:
            continue
        d = dirs[r0:r1, c0:c1]
        centroid = (d * w[..., None]).reshape(-1, 3).sum(0) if w.sum() > 0 else d.reshape(-1, 3).mean(0)
        n = np.linalg.norm(centroid)
        centroid = centroid / n if n > 0 else d[(r1 - r0) // 2, (c1 - c0) // 2]
        lights.append((centroid, e))
    lights.sort(key=lambda de: -float(de[1] @ LUMINANCE))
    return lights


def world_lights(image, count, name='World'):
    """Engine SUN light dicts (units.py) for an equirectangular radiance map, sampled by median_cut."""
    out = []
    for k, (towards, e) in enumerate(median_cut(image, count)):
        strength = float(e.max())
        out.append({'type': 'SUN', 'direction': tuple(float(x) for x in -towards),
                    'color': tuple(float(x) for x in e / strength), 'strength': strength, 'name': f"{name} {k}"})
    return out


def total_irradiance(image):
    """The integral of the radiance over the sphere, per channel (W/m^2): what world_lights preserves."""
    L = check_map(image)
    return (L * pixel_solid_angles(*L.shape[:2])[..., None]).reshape(-1, 3).sum(0)
