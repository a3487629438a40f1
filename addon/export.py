"""Per-frame exports: the radiance volume as an OpenVDB sequence, a UV-space OpenEXR sequence.

File names end in the frame number (<name>_0001.vdb), which is how Blender's Volume and Image
sequences find the frame. Every file is written to a temporary name and renamed into place.

The file side of the exports: no bpy. The UV rasterizer (ln.rasterize_uv, uv_raster.h), the grid
sampler, and the VDB and EXR writers are the engine's (through bridge.py). The UV-space texture
samples the radiance grid at each texel's surface point (grid_texture), the value the per-pixel
preview shows at that point, not an interpolation between vertices.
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


def _write_replacing(path, write):
    """write(temporary path) beside path (same suffix, so the writer picks the format), then renamed
    onto it: a reader never sees half a file; the temporary file is removed if write fails."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(path)[1], dir=os.path.dirname(path))
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    grids = {"radiance": np.ascontiguousarray(volume, np.float32)}
    if solid is not None:
        grids["density"] = np.ascontiguousarray(solid, np.float32)
    _write_replacing(path, lambda tmp: bridge.native().write_vdb(tmp, grids, [float(x) for x in origin],
                                                                 float(voxel_size)))
    return path


def uv_texture(uv, corner_values, size, seam_rings=2):
    """Per-corner values rasterized over the UV layout by the engine (ln.rasterize_uv): float32
    (size, size, 4), row 0 at the bottom as Blender stores images. uv: (T,3,2) UV of each
    loop-triangle corner; corner_values: (T,3,C), C 1 or 3. Texel (row y, column x) samples uv
    ((x+0.5)/size, (y+0.5)/size); seam_rings rings of uncovered texels take their covered
    neighbours' mean (so bilinear lookups at UV seams do not pull in black); alpha is 1 on covered
    texels, else 0."""
    values, covered = bridge.native().rasterize_uv(uv, corner_values, int(size), int(seam_rings))
    return _rgba(values, covered)


def grid_texture(uv, corner_points, sample, size, seam_rings=2):
    """The radiance grid in UV space: each covered texel's surface point (corner_points (T,3,3),
    world metres, interpolated as uv_texture does) sampled by sample(points (P,3)) -> (P,C), then
    seam_rings rings of seam padding. Returns float32 (size, size, 4) as uv_texture."""
    ln = bridge.native()
    points, covered = ln.rasterize_uv(uv, corner_points, int(size))
    at_surface = points[covered]
    v = np.asarray(sample(at_surface), np.float32).reshape(len(at_surface), -1)
    values = np.zeros(covered.shape + (v.shape[1],), np.float32)
    values[covered] = v
    return _rgba(ln.fill_seams(values, covered, int(seam_rings)), covered)


def grid_sampler(volume, mask, origin, voxel_size):
    """sample(points (P,3) world metres) -> (P,C): trilinear in the radiance volume (nx,ny,nz[,C])
    padded outward from mask as the per-pixel preview pads it (ln.pad_grid), voxel centres at
    origin + (i + 1/2) voxel_size (ln.sample_grid), so a texel holds what the preview shows there."""
    ln = bridge.native()
    padded = bridge.pad_grid(np.asarray(volume, np.float32), mask)
    h = float(voxel_size)
    index_to_world = np.eye(4)
    index_to_world[:3, :3] *= h
    index_to_world[:3, 3] = np.asarray(origin, np.float64) + 0.5 * h
    return lambda points: ln.sample_grid(padded, index_to_world, np.asarray(points, np.float32))


def _rgba(values, covered):
    """(size, size, C) values and (size, size) coverage -> (size, size, 4): grey repeated into RGB."""
    img = np.zeros(covered.shape + (4,), np.float32)
    img[..., :3] = values[..., :3] if values.shape[-1] >= 3 else values[..., :1]
    img[..., 3] = covered
    return img


def write_exr_frame(folder, obj_name, frame, rgba):
    """Writes one frame's UV-space texture (uv_texture, grid_texture) as a float RGBA OpenEXR with
    the engine's writer (row 0 at the bottom, as Blender loads it); returns the path."""
    path = exr_path(folder, obj_name, frame)
    _write_replacing(path, lambda tmp: bridge.native().write_exr(tmp, np.ascontiguousarray(rgba, np.float32)))
    return path
