"""Module-level regressions of the fuzz campaign (issue 17): each test holds the reproducer of one
defect, and asserts the documented outcome (a result, or ValueError / MemoryError / OSError /
Cancelled with a message naming what was wrong) instead of the crash, the abort or the wrong
answer the campaign saw. tests/native/test_resources.cpp and test_vdb_read.cpp hold the C++ side."""

import os
import time

import numpy as np
import pytest


def box(lo=0.0, hi=1.0, drop_top=False):
    c = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], np.float32)
    v = (lo + c * (hi - lo)).astype(np.float32)
    t = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    return v, (t[[0, 1, 3, 4, 5, 6, 7, 8, 9, 10, 11]] if drop_top else t)


def one_seed(n, value=0.0):
    s = np.full((n, n, n), np.inf, np.float32)
    s[0, 0, 0] = value
    return s


def test_threads_beyond_the_hardware_are_clamped(ln):
    # 40,000 made libgomp exit the process; 100,000 gave SIGSEGV.
    sigma = np.ones((8, 8, 8), np.float32)
    ref = ln.shortest_paths(sigma, one_seed(8), 0.1)
    for threads in (40000, 100000):
        np.testing.assert_array_equal(ln.shortest_paths(sigma, one_seed(8), 0.1, threads=threads), ref)


def test_shortest_paths_reentered_from_its_callback(ln):
    # The nested call reused the thread's workspace under the outer one: SIGSEGV at 200^3, and at
    # 20^3 thousands of wrong +inf voxels. Every result must now equal the plain one.
    n = 48
    sigma = np.full((n, n, n), 2.0, np.float32)
    ref = ln.shortest_paths(sigma, one_seed(n), 0.01, connectivity=6)
    inner = []

    def progress(f):
        if len(inner) < 3:
            inner.append(ln.shortest_paths(np.ones((20, 20, 20), np.float32), one_seed(20), 0.05))
        return False

    got = ln.shortest_paths(sigma, one_seed(n), 0.01, connectivity=6, progress=progress)
    np.testing.assert_array_equal(got, ref)
    small = ln.shortest_paths(np.ones((20, 20, 20), np.float32), one_seed(20), 0.05)
    for r in inner:
        np.testing.assert_array_equal(r, small)


def test_mean_chord_length_validates_its_mesh(ln):
    v, t = box()
    t = t.copy()
    t[3, 1] = 1000  # was read past the vertex array (ASan heap-buffer-overflow READ)
    with pytest.raises(ValueError, match="vertex 1000"):
        ln.mean_chord_length(v, t)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_grid_origins(ln, bad):
    v, t = box()
    mask = np.ones((4, 4, 4), bool)
    origin = (0.0, bad, 0.0)
    with pytest.raises(ValueError, match="origin"):
        ln.material_coords(v, t, v, origin, 0.3, mask)
    with pytest.raises(ValueError, match="origin"):
        ln.carry_vertex_field(v, t, np.ones(8, np.float32), origin, 0.3, mask)
    with pytest.raises(ValueError, match="origin"):
        ln.sample_points(np.ones((4, 4, 4), np.float32), mask, origin, 0.3, np.zeros((2, 3), np.float32))


def test_surface_map_of_big_triangles_on_a_tiny_grid_is_quick(ln):
    # 1,000 triangles of 2 m on a 1 mm grid took 3.5 minutes (every triangle sampled at half a voxel).
    tri = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    v = np.concatenate([tri + [0, 0, 0.0005 + 1e-7 * i] for i in range(1000)]).astype(np.float32)
    t = np.arange(3000, dtype=np.int32).reshape(1000, 3)
    mask = np.ones((4, 4, 4), bool)
    start = time.perf_counter()
    out = ln.carry_vertex_field(v, t, np.ones(3000, np.float32), (0.0, 0.0, 0.0), 0.00025, mask)
    coords = ln.material_coords(v, t, v, (0.0, 0.0, 0.0), 0.00025, mask)
    assert time.perf_counter() - start < 20.0
    assert np.all(out == 1.0)
    assert np.all(coords["triangle"] >= 0)


def write_zip_vdb(ln, path):
    g = (np.arange(32 ** 3, dtype=np.float32).reshape(32, 32, 32) % 17) + 0.5
    ln.write_vdb(path, {"density": g}, (0.0, 0.0, 0.0), 0.1)


def test_damaged_vdb_files_give_oserror_quickly(ln, tmp_path):
    # Truncated or bit-flipped files made OpenVDB run for up to 57 s and grow to 9 GB, or corrupt
    # the heap; the reader now runs in a child process with limits and a deadline.
    path = str(tmp_path / "good.vdb")
    write_zip_vdb(ln, path)
    good = open(path, "rb").read()
    rng = np.random.default_rng(17)
    damaged = [good[:200], good[: len(good) // 2]]
    for _ in range(10):
        b = bytearray(good)
        for i in rng.integers(0, len(b), 4):
            b[i] ^= 1 << int(rng.integers(8))
        damaged.append(bytes(b))
    bad = str(tmp_path / "bad.vdb")
    for data in damaged:
        with open(bad, "wb") as f:
            f.write(data)
        start = time.perf_counter()
        for call in (lambda: ln.read_vdb(bad, max_bytes=64e6), lambda: ln.list_vdb_grids(bad)):
            try:
                call()
            except (OSError, ValueError, MemoryError) as e:
                assert str(e), "an error must say what was wrong"
        assert time.perf_counter() - start < 30.0
    assert ln.read_vdb(path)["data"].shape == (32, 32, 32)  # and this process is fine


def test_hostile_compressed_size_is_contained(ln, tmp_path):
    # The reproducer of the heap overflow in OpenVDB's unzipFromStream: a leaf's compressed-size
    # field set to "3,206 bytes stored" in a 2,048-byte leaf buffer.
    path = str(tmp_path / "zip.vdb")
    write_zip_vdb(ln, path)
    good = open(path, "rb").read()
    offsets = [o for o in range(len(good) - 8) if 64 <= int.from_bytes(good[o:o + 8], "little") <= 4096][:30]
    assert offsets
    bad = str(tmp_path / "bad.vdb")
    for o in offsets:
        with open(bad, "wb") as f:
            f.write(good[:o] + (-3206).to_bytes(8, "little", signed=True) + good[o + 8:])
        try:
            ln.read_vdb(bad)
        except (OSError, ValueError, MemoryError):
            pass
    assert ln.read_vdb(path)["data"].shape == (32, 32, 32)
    os.remove(bad)
