"""Reference implementations, in numpy, of the engine's grid padding and z-slice packing
(native/include/lucent/grid_pad.h, slice_atlas.h), written from their documented contracts. The
Blender tests use them where the engine's bound functions are not there yet, and compare both
where they are."""

import itertools
import math

import numpy as np

# 26 neighbour offsets in the order pad_grid prefers them: nearest first (squared distance 1, 2, 3),
# then the lowest source index, which for a C-order grid is the lexicographically smallest offset.
_OFFSETS = sorted((o for o in itertools.product((-1, 0, 1), repeat=3) if o != (0, 0, 0)),
                  key=lambda o: (sum(x * x for x in o), o))


def pad(volume, mask, rings=1):
    vol = np.array(volume, np.float32)
    filled = np.asarray(mask, bool).copy()
    if vol.ndim == 3:
        vol = vol[..., None]
    n = np.array(filled.shape)
    for _ in range(rings):
        src_filled = np.pad(filled, 1)
        src_vol = np.pad(vol, ((1, 1), (1, 1), (1, 1), (0, 0)))
        out = vol.copy()
        new = np.zeros_like(filled)
        # Reverse priority order: a better neighbour assigned later overrides a worse one.
        for o in reversed(_OFFSETS):
            sl = tuple(slice(1 + d, 1 + d + size) for d, size in zip(o, n))
            take = ~filled & src_filled[sl]
            out[take] = src_vol[sl][take]
            new |= take
        vol, filled = out, filled | new
    return vol if np.ndim(volume) == 4 else vol[..., 0]


def pack(grid, border=1, columns=None):
    """The z-slice atlas (texel x = col*tw + border + i, y = row*th + border + j; borders repeat the
    edge). Returns (rgba (H, W, 4), layout dict)."""
    grid = np.asarray(grid, np.float32)
    if grid.ndim == 3:
        grid = np.repeat(grid[..., None], 3, -1)
    nx, ny, nz, _ = grid.shape
    columns = columns or int(math.ceil(math.sqrt(nz)))
    rows = -(-nz // columns)
    tw, th = nx + 2 * border, ny + 2 * border
    out = np.zeros((rows * th, columns * tw, 4), np.float32)
    out[..., 3] = 1.0
    ii = np.clip(np.arange(tw) - border, 0, nx - 1)
    jj = np.clip(np.arange(th) - border, 0, ny - 1)
    for k in range(nz):
        col, row = k % columns, k // columns
        tile = grid[:, :, k, :3][np.ix_(ii, jj)]  # (tw, th, 3), x first
        out[row * th:(row + 1) * th, col * tw:(col + 1) * tw, :3] = tile.transpose(1, 0, 2)
    layout = {'border': border, 'tile_width': tw, 'tile_height': th, 'columns': columns}
    return out, layout
