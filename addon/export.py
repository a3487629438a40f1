"""Per-frame exports: the radiance volume as an OpenVDB sequence, a UV-space OpenEXR sequence.

File names end in the frame number (<name>_0001.vdb), which is how Blender's Volume and Image
sequences find the frame. Every file is written to a temporary name and renamed into place.

The file side of the exports: no bpy. The UV rasterizer (rasterize_uv) is plain numpy; the VDB and
EXR writers are the engine's (through bridge.py).
"""

import os
import tempfile

import numpy as np

from . import bridge, cache


def vdb_path(folder, obj_name, frame):
    s = cache.safe_name(obj_name)
    return os.path.join(folder, "vdb", s, f"{s}_{int(frame):04d}.vdb")


def exr_path(folder, obj_name, frame):
    s = cache.safe_name(obj_name)
    return os.path.join(folder, "exr", s, f"{s}_{int(frame):04d}.exr")


def check_vdb_writer():
    """Writes a one-voxel VDB to a temporary folder so a missing writer fails before any bake;
    raises whatever the writer raises."""
    with tempfile.TemporaryDirectory() as d:
        bridge.native().write_vdb(os.path.join(d, "probe.vdb"), {"radiance": np.zeros((1, 1, 1, 3), np.float32)},
                                  (0.0, 0.0, 0.0), 1.0)


def write_vdb_frame(folder, obj_name, frame, volume, origin, voxel_size, solid=None):
    """Writes the radiance volume of one frame; returns the path.

    volume: float (nx,ny,nz[,3]) radiance in emission-shader units (grid 'radiance'); solid: bool
    (nx,ny,nz) inside voxels, written as a float grid 'density' so the Volume renders with a
    Principled Volume as is. origin: (3,) world corner of voxel (0,0,0), metres; voxel_size: metres.
    """
    path = vdb_path(folder, obj_name, frame)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    grids = {"radiance": np.ascontiguousarray(volume, np.float32)}
    if solid is not None:
        grids["density"] = np.ascontiguousarray(solid, np.float32)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".vdb", dir=os.path.dirname(path))
    os.close(fd)
    try:
        bridge.native().write_vdb(tmp, grids, [float(x) for x in origin], float(voxel_size))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def rasterize_uv(uv, triangles, values, size, pad=2):
    """Rasterizes per-vertex values over the UV layout.

    uv: float (T,3,2) UV of each loop-triangle corner; triangles: int (T,3) vertex ids into values;
    values: float (V,C). size: image width = height, pixels. Pixel (row y, column x) samples
    uv ((x+0.5)/size, (y+0.5)/size), row 0 at the bottom as Blender stores images, and takes the
    barycentric interpolation of the three corners' values of the triangle that covers it.
    Uncovered pixels within pad pixels of a covered one take their covered neighbours' mean
    (so bilinear lookups at UV seams do not pull in black); alpha is 1 on covered pixels, else 0.
    Returns float32 (size, size, 4).
    """
    uv = np.asarray(uv, np.float64)
    tris = np.asarray(triangles, np.int64)
    vals = np.asarray(values, np.float32)
    C = vals.shape[1]
    img = np.zeros((size, size, 4), np.float32)
    covered = np.zeros((size, size), bool)
    p = uv * size - 0.5  # pixel-centre coordinates: centre of pixel x sits at x
    for t in range(len(tris)):
        a, b, c = p[t]
        x0, y0 = np.floor(np.minimum(np.minimum(a, b), c)).astype(int)
        x1, y1 = np.ceil(np.maximum(np.maximum(a, b), c)).astype(int)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, size - 1), min(y1, size - 1)
        if x1 < x0 or y1 < y0:
            continue
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        if abs(det) < 1e-12:
            continue
        xs, ys = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
        w1 = ((xs - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (ys - a[1])) / det
        w2 = ((b[0] - a[0]) * (ys - a[1]) - (xs - a[0]) * (b[1] - a[1])) / det
        w0 = 1.0 - w1 - w2
        eps = -1e-9
        inside = (w0 >= eps) & (w1 >= eps) & (w2 >= eps)
        if not inside.any():
            continue
        yy, xx = ys[inside], xs[inside]
        v = (w0[inside, None] * vals[tris[t, 0]] + w1[inside, None] * vals[tris[t, 1]]
             + w2[inside, None] * vals[tris[t, 2]])
        img[yy, xx, :C] = v
        covered[yy, xx] = True
    if C == 1:
        img[..., 1] = img[..., 0]
        img[..., 2] = img[..., 0]
    img[..., 3] = covered
    # Seam padding: a few rings of the mean of covered 4-neighbours.
    filled = covered.copy()
    for _ in range(pad):
        acc = np.zeros((size, size, 3), np.float32)
        cnt = np.zeros((size, size), np.float32)
        for dy, dx in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            src = np.roll(np.roll(filled, dy, 0), dx, 1)
            col = np.roll(np.roll(img[..., :3], dy, 0), dx, 1)
            # np.roll wraps around: the row or column that wrapped has no neighbour.
            if dy:
                src[0 if dy == 1 else -1, :] = False
            if dx:
                src[:, 0 if dx == 1 else -1] = False
            acc += col * src[..., None]
            cnt += src
        ring = (~filled) & (cnt > 0)
        img[ring, :3] = acc[ring] / cnt[ring, None]
        filled |= ring
    return img


def write_exr_frame(folder, obj_name, frame, uv, triangles, radiance, size=256):
    """Rasterizes the radiance into UV space (rasterize_uv) and writes it as a float RGBA OpenEXR
    with the engine's writer (row 0 at the bottom, as Blender loads it); returns the path."""
    path = exr_path(folder, obj_name, frame)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    rgba = rasterize_uv(uv, triangles, radiance, size)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".exr", dir=os.path.dirname(path))
    os.close(fd)
    try:
        bridge.native().write_exr(tmp, rgba)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
