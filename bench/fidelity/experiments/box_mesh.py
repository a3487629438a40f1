"""The axis-aligned box the experiments bake: 8 corners, 12 outward-wound triangles."""
import numpy as np


def box(lo, hi):
    """(vertices (8,3) float32, triangles (12,3) int32) of the box [lo, hi] (metres)."""
    v = np.array([[hi[0] if c & 1 else lo[0], hi[1] if c & 2 else lo[1], hi[2] if c & 4 else lo[2]]
                  for c in range(8)], np.float32)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    return v, f
