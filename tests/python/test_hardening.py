"""Module-level regressions of the fuzz campaign (issue 17): each test holds the reproducer of one
defect, and asserts the documented outcome (a result, or ValueError / MemoryError / OSError /
Cancelled with a message naming what was wrong) instead of the crash, the abort or the wrong
answer the campaign saw. tests/native/test_resources.cpp and test_vdb_read.cpp hold the C++ side."""

import os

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
        with pytest.warns(RuntimeWarning, match="hardware threads"):
            got = ln.shortest_paths(sigma, one_seed(8), 0.1, threads=threads)
        np.testing.assert_array_equal(got, ref)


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


def test_surface_map_of_big_triangles_on_a_tiny_grid_ends(ln):
    # 1,000 triangles of 2 m on a 1 mm grid took 3.5 minutes (every triangle sampled at half a voxel).
    tri = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    v = np.concatenate([tri + [0, 0, 0.0005 + 1e-7 * i] for i in range(1000)]).astype(np.float32)
    t = np.arange(3000, dtype=np.int32).reshape(1000, 3)
    mask = np.ones((4, 4, 4), bool)
    # The work bound itself is checked in C++ (Resources.SurfaceMapWorkIsBoundedByTheGrid counts the
    # samples); a regression would hang this test until pytest's caller gives up.
    out = ln.carry_vertex_field(v, t, np.ones(3000, np.float32), (0.0, 0.0, 0.0), 0.00025, mask)
    coords = ln.material_coords(v, t, v, (0.0, 0.0, 0.0), 0.00025, mask)
    assert np.all(out == 1.0)
    assert np.all(coords["triangle"] >= 0)


def write_zip_vdb(ln, path):
    g = (np.arange(32 ** 3, dtype=np.float32).reshape(32, 32, 32) % 17) + 0.5
    ln.write_vdb(path, {"density": g}, (0.0, 0.0, 0.0), 0.1)


def test_damaged_vdb_files_give_typed_errors(ln, tmp_path):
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
        for call in (lambda: ln.read_vdb(bad, max_bytes=64e6), lambda: ln.list_vdb_grids(bad)):
            try:
                call()
            except (OSError, ValueError, MemoryError) as e:
                assert str(e), "an error must say what was wrong"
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


# ---------------------------------------------------------------------------------------------
# The bindings (native/bindings): errors that came back untyped, lost, or as a crash.
class CallbackError(Exception):
    pass


def test_a_raising_callback_comes_back_as_itself(ln):
    # inside='winding' polls inside its parallel region: this was std::terminate (SIGABRT), then
    # "error_already_set called while Python error indicator not set" instead of the error.
    v, t = box(drop_top=True)
    calls = []

    def progress(f):
        calls.append(f)
        if len(calls) > 1:
            raise CallbackError("stop here")
        return False

    with pytest.raises(CallbackError, match="stop here"):
        ln.voxelize(v, t, resolution=48, inside="winding", progress=progress)


def test_a_callback_returning_a_non_bool_is_a_value_error(ln):
    v, t = box(drop_top=True)
    with pytest.raises(ValueError, match="progress callback must return None or a bool, got str"):
        ln.voxelize(v, t, resolution=48, inside="vote", progress=lambda f: "yes")
    assert ln.voxelize(v, t, resolution=8, progress=lambda f: np.bool_(False)).shape


def test_memory_budgets_saturate_instead_of_wrapping(ln):
    # 1e30 bytes became 0 after the cast, which read as a refusal.
    v, t = box()
    assert ln.voxelize(v, t, resolution=8, memory_budget=1e30).shape == (10, 10, 10)
    assert ln.BakeParams(memory_budget=1e30).memory_budget > 2**60
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="memory_budget"):
            ln.voxelize(v, t, resolution=8, memory_budget=bad)


def test_threads_over_the_hardware_warn_and_clamp(ln):
    sigma = np.ones((6, 6, 6), np.float32)
    with pytest.warns(RuntimeWarning, match="hardware threads"):
        ln.shortest_paths(sigma, one_seed(6), 0.1, threads=40000)
    with pytest.warns(RuntimeWarning, match="hardware threads"):
        p = ln.BakeParams(threads=100000)
    assert 1 <= p.threads <= os.cpu_count()
    with pytest.raises(ValueError, match="threads"):
        ln.BakeParams(threads=-1)


def test_bake_with_no_points(ln):
    # points of shape (0, 3): memcpy was handed a null pointer.
    v, t = box(0.0, 0.02)
    sun = ln.Light(type="SUN", direction=(0, 0, -1), strength=5.0)
    r = ln.bake(v, t, [sun], [ln.Medium()], ln.BakeParams(resolution=8), points=np.zeros((0, 3), np.float32))
    assert r["radiance"].shape[0] == 0


def test_write_vdb_refuses_a_voxel_size_openvdb_cannot_hold(ln, tmp_path):
    g = np.ones((2, 2, 2), np.float32)
    for h in (1e-30, 1e-5, 1e30):  # OpenVDB's own limit is near 1.2e-5 m
        with pytest.raises(ValueError, match="voxel"):
            ln.write_vdb(str(tmp_path / "x.vdb"), {"density": g}, (0.0, 0.0, 0.0), h)


def test_wrong_typed_keys_are_named(ln):
    with pytest.raises(ValueError, match="strength must be a number, got str"):
        ln.Light(type="SUN", strength="bright")
    with pytest.raises(ValueError, match="ior must be a number, got list"):
        ln.Medium(ior=[1.4, 1.5])


def test_masks_must_hold_bools_or_numbers(ln):
    # A mask of strings made pybind11's cast return nothing, and the copy read from null (SIGSEGV).
    field = np.ones((7, 1, 5), np.float32)
    with pytest.raises(ValueError, match="valid must hold bools or numbers"):
        ln.sample_points(field, np.full((7, 1, 5), "Tru"), (0.0, 0.0, 0.0), 0.1, np.zeros((3, 3), np.float32))
    v, t = box()
    with pytest.raises(ValueError, match="shape\\[1\\] must be an integer"):
        ln.voxelize_on(v, t, (0.0, 0.0, 0.0), 0.1, (4, "x", 4))


def test_vdb_reads_can_be_cancelled(ln, tmp_path):
    path = str(tmp_path / "c.vdb")
    write_zip_vdb(ln, path)
    with pytest.raises(ln.Cancelled):
        ln.read_vdb(path, progress=lambda f: True)
    with pytest.raises(ln.Cancelled):
        ln.list_vdb_grids(path, progress=lambda f: True)


def test_material_coords_can_be_cancelled(ln):
    tri = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    v = np.concatenate([tri + [0, 0, 0.0005 + 1e-7 * i] for i in range(300)]).astype(np.float32)
    t = np.arange(900, dtype=np.int32).reshape(300, 3)
    mask = np.ones((4, 4, 4), bool)
    with pytest.raises(ln.Cancelled):
        ln.material_coords(v, t, v, (0.0, 0.0, 0.0), 0.00025, mask, progress=lambda f: True)
    with pytest.raises(ln.Cancelled):
        ln.carry_vertex_field(v, t, np.ones(900, np.float32), (0.0, 0.0, 0.0), 0.00025, mask, progress=lambda f: True)


def test_file_bytes_in_messages_and_names_are_escaped(ln, tmp_path):
    # Fuzz seed 101 input 231: a map type name whose length field was damaged ran into the file's
    # binary data; the message was not UTF-8, and PyErr_SetString raised a bare OSError() instead.
    path = str(tmp_path / "g.vdb")
    write_zip_vdb(ln, path)
    good = open(path, "rb").read()
    at = good.find(b"UniformScaleTranslateMap")
    assert at > 4 and good[at - 4:at] == (24).to_bytes(4, "little")
    bad = tmp_path / "map.vdb"
    bad.write_bytes(good[:at - 4] + (24 + 40).to_bytes(4, "little") + good[at:])
    for read in (ln.list_vdb_grids, ln.read_vdb):
        with pytest.raises(OSError, match=r"could not read .*map\.vdb: .*UniformScaleTranslateMap") as e:
            read(str(bad))
        assert e.value.args and "\\x" in str(e.value)
    # A grid name that is not UTF-8 comes back escaped (pybind11's cast raised UnicodeDecodeError).
    odd = tmp_path / "name.vdb"
    odd.write_bytes(good.replace(b"density", b"dens\xffty"))  # same length: the name's every copy
    assert [g["name"] for g in ln.list_vdb_grids(str(odd))] == ["dens\\xffty"]
    assert ln.read_vdb(str(odd))["name"] == "dens\\xffty"


def test_arrays_for_integers_are_named(ln):
    # numpy's own TypeError ("only integer scalar arrays can be converted to a scalar index") came
    # through for an array where an integer belongs (fuzz seed 101, Light, render_rsm, bake).
    with pytest.raises(ValueError, match="Light.area_samples must be an integer, got ndarray"):
        ln.Light(type="AREA", area_samples=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="resolution must be an integer, got ndarray"):
        ln.BakeParams(resolution=np.array([1.5]))


def test_huge_integers_are_range_errors(ln):
    # area_samples=2**70 overflowed pybind11's cast: "Unable to cast Python instance" (RuntimeError).
    with pytest.raises(ValueError, match="area_samples is out of the int range"):
        ln.Light(type="AREA", area_samples=2**70)


def test_uv_rasterizer_limits(ln):
    # Fuzz reproducers for the UV export's rasterizer: UVs of 1e30 (UBSan float-cast-overflow in the
    # bounding box), fill_seams with rings=2**31-1 (the whole image scanned that many times: a hang),
    # and T overlapping full-image triangles (T * size^2 work) that Ctrl-C and the callback now stop.
    uv = np.array([[[-1e30, -1e30], [1e30, -1e30], [0, 1e30]]], np.float32)
    values, covered = ln.rasterize_uv(uv, np.ones((1, 3, 1), np.float32), 8)
    assert covered.all() and np.allclose(values, 1.0)
    image = np.zeros((64, 64, 1), np.float32)
    image[3, 5] = 2.0
    mask = np.zeros((64, 64), bool)
    mask[3, 5] = True
    np.testing.assert_array_equal(ln.fill_seams(image, mask, rings=2**31 - 1), ln.fill_seams(image, mask, rings=128))
    assert (ln.fill_seams(image, mask, rings=2**31 - 1) == 2.0).all()
    with pytest.raises(ValueError, match="rings must be >= 0"):
        ln.fill_seams(image, mask, rings=-1)
    many = np.tile(np.array([[[0, 0], [2, 0], [0, 2]]], np.float32), (64, 1, 1))
    with pytest.raises(ln.Cancelled):
        ln.rasterize_uv(many, np.ones((64, 3, 1), np.float32), 512, progress=lambda f: True)
    with pytest.raises(ValueError, match="corner_values must have 1 to 64 channels"):
        ln.rasterize_uv(many, np.ones((64, 3, 65), np.float32), 8)
